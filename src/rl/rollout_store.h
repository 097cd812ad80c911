// On-policy rollouts: T lockstep steps of num_envs environments, time-major (row t * num_envs
// + e), with the behaviour policy's log-probabilities, and the episodes they contain. The
// policy-gradient learners (MAML/ANIL/CAVIA, PPO) fill one per iteration, compute returns and
// advantages (rl/returns.h) and update from it; a VAE's buffer of recent trajectories reads its
// episodes.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "rl/evaluation.h"
#include "rl/returns.h"

namespace apb::rl {

// One episode (or the part of one that the store holds) of one environment.
struct EpisodeSpan {
  int env = 0;
  int64_t first_step = 0;  // t of its first row
  int64_t length = 0;      // rows t = first_step .. first_step + length - 1
  bool complete = false;   // ended by termination or truncation inside the store
};

class RolloutStore {
 public:
  RolloutStore(int num_envs, int64_t max_steps, int obs_dim, int act_dim);

  // Appends one step; log_prob: (num_envs) of the actions taken. Throws when full or when the
  // step's shapes differ from the store's.
  void Add(const StepRows& step, std::span<const float> log_prob);
  void Clear() { steps_ = 0; }

  RolloutShape shape() const { return {steps_, num_envs_}; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  std::span<const float> obs() const { return Rows(obs_, obs_dim_); }            // (rows x obs_dim)
  std::span<const float> action() const { return Rows(action_, act_dim_); }      // (rows x act_dim)
  std::span<const float> reward() const { return Rows(reward_, 1); }             // (rows)
  std::span<const float> next_obs() const { return Rows(next_obs_, obs_dim_); }  // (rows x obs_dim)
  std::span<const uint8_t> terminated() const { return Flags(terminated_); }     // (rows)
  std::span<const uint8_t> truncated() const { return Flags(truncated_); }       // (rows)
  std::span<const float> log_prob() const { return Rows(log_prob_, 1); }         // (rows)

  // The episodes held, environment by environment, in time order; the last one of an
  // environment is incomplete when the store ends mid-episode (and the first one when the
  // rollout began mid-episode: its first_step is 0 then, as for any).
  std::vector<EpisodeSpan> Episodes() const;

 private:
  std::span<const float> Rows(const std::vector<float>& v, int width) const {
    return {v.data(), static_cast<size_t>(steps_ * num_envs_ * width)};
  }
  std::span<const uint8_t> Flags(const std::vector<uint8_t>& v) const {
    return {v.data(), static_cast<size_t>(steps_ * num_envs_)};
  }

  int num_envs_, obs_dim_, act_dim_;
  int64_t max_steps_, steps_ = 0;
  std::vector<float> obs_, action_, reward_, next_obs_, log_prob_;  // (max_steps*num_envs x dim)
  std::vector<uint8_t> terminated_, truncated_;                     // (max_steps*num_envs)
};

}  // namespace apb::rl
