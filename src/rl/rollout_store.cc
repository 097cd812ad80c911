#include "rl/rollout_store.h"

#include <algorithm>
#include <string>

#include "common/error.h"

namespace apb::rl {

RolloutStore::RolloutStore(int num_envs, int64_t max_steps, int obs_dim, int act_dim)
    : num_envs_(num_envs), obs_dim_(obs_dim), act_dim_(act_dim), max_steps_(max_steps) {
  if (num_envs < 1 || max_steps < 1 || obs_dim < 1 || act_dim < 1)
    throw Error("rollout store: num_envs, max_steps, obs_dim and act_dim must be >= 1");
  const size_t rows = static_cast<size_t>(max_steps) * num_envs;
  obs_.resize(rows * obs_dim);
  next_obs_.resize(rows * obs_dim);
  action_.resize(rows * act_dim);
  reward_.resize(rows);
  log_prob_.resize(rows);
  terminated_.resize(rows);
  truncated_.resize(rows);
}

void RolloutStore::Add(const StepRows& step, std::span<const float> log_prob) {
  if (steps_ == max_steps_)
    throw Error("rollout store: full after " + std::to_string(max_steps_) + " steps");
  if (step.num_envs != num_envs_ || step.obs_dim != obs_dim_ || step.act_dim != act_dim_ ||
      log_prob.size() != static_cast<size_t>(num_envs_))
    throw Error("rollout store: a step of " + std::to_string(step.num_envs) + " environments (" +
                std::to_string(step.obs_dim) + " obs, " + std::to_string(step.act_dim) +
                " actions), expected " + std::to_string(num_envs_) + " (" +
                std::to_string(obs_dim_) + ", " + std::to_string(act_dim_) + ")");
  const size_t row = static_cast<size_t>(steps_) * num_envs_;
  std::copy(step.obs.begin(), step.obs.end(), obs_.begin() + row * obs_dim_);
  std::copy(step.next_obs.begin(), step.next_obs.end(), next_obs_.begin() + row * obs_dim_);
  std::copy(step.action.begin(), step.action.end(), action_.begin() + row * act_dim_);
  std::copy(step.reward.begin(), step.reward.end(), reward_.begin() + row);
  std::copy(step.terminated.begin(), step.terminated.end(), terminated_.begin() + row);
  std::copy(step.truncated.begin(), step.truncated.end(), truncated_.begin() + row);
  std::copy(log_prob.begin(), log_prob.end(), log_prob_.begin() + row);
  ++steps_;
}

std::vector<EpisodeSpan> RolloutStore::Episodes() const {
  std::vector<EpisodeSpan> out;
  for (int e = 0; e < num_envs_; ++e) {
    int64_t first = 0;
    for (int64_t t = 0; t < steps_; ++t) {
      const size_t i = static_cast<size_t>(t) * num_envs_ + e;
      if (terminated_[i] || truncated_[i]) {
        out.push_back({e, first, t + 1 - first, true});
        first = t + 1;
      }
    }
    if (first < steps_) out.push_back({e, first, steps_ - first, false});
  }
  return out;
}

}  // namespace apb::rl
