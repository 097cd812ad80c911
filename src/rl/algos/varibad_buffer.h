// VariBAD's VAE buffer (baselines.md §6.1): a ring of the latest whole BAMDP rollouts, one
// trajectory per environment of an on-policy rollout (all its `steps` rows, across the episode
// boundaries inside the meta-episode), sampled by trajectory and gathered time-major for the
// encoder. rl/trajectory_buffer.h holds single episodes instead; the belief runs across them.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"
#include "rl/rollout_store.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

// A batch of B trajectories of T steps, time-major (row t * B + b).
struct TrajectoryBatch {
  int64_t steps = 0, batch = 0;
  std::vector<float> obs, action, reward, next_obs;  // (T*B x dim)
};

class VaribadBuffer {
 public:
  VaribadBuffer(int64_t capacity, int64_t steps, int obs_dim, int act_dim);

  // Adds every environment's column of `rollout`, which must hold exactly `steps` steps.
  void Add(const RolloutStore& rollout);
  int64_t size() const { return size_; }
  int64_t steps() const { return steps_; }

  // `count` trajectories drawn uniformly with replacement, gathered into `out`.
  void Sample(int count, Rng& rng, TrajectoryBatch& out) const;
  // The trajectories in `slots` (each < size()), gathered into `out`.
  void Gather(std::span<const int64_t> slots, TrajectoryBatch& out) const;

  void Save(h5::File& f, const std::string& group) const;
  void Load(const h5::File& f, const std::string& group);

 private:
  int64_t capacity_, steps_;
  int obs_dim_, act_dim_;
  int64_t size_ = 0, next_ = 0;
  std::vector<float> obs_, action_, reward_, next_obs_;  // (capacity x steps x dim)
};

}  // namespace apb::rl
