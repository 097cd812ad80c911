// A ring of recent whole episodes (VariBAD's VAE buffer, baselines.md §6): each slot holds one
// episode of at most max_length steps with its length and whether it ended by termination;
// filled from the complete episodes of an on-policy rollout, sampled by episode. The oldest
// episode is overwritten once the ring is full.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "common/rng.h"
#include "rl/rollout_store.h"

namespace apb::rl {

class TrajectoryBuffer {
 public:
  TrajectoryBuffer(int64_t capacity, int64_t max_length, int obs_dim, int act_dim);

  // Appends every complete episode of `rollout` no longer than max_length (environment by
  // environment, in time order); returns how many were added.
  int64_t AddEpisodes(const RolloutStore& rollout);

  int64_t size() const { return size_; }          // episodes held
  int64_t total_added() const { return total_; }
  // Slot of the i-th oldest episode held, i in [0, size()).
  int64_t Slot(int64_t i) const;
  // `count` slots drawn uniformly with replacement from rng.
  std::vector<int64_t> SampleSlots(int count, Rng& rng) const;

  // The episode in a slot: `length` rows of each array.
  int64_t length(int64_t slot) const { return length_[slot]; }
  bool terminated(int64_t slot) const { return terminated_[slot] != 0; }
  std::span<const float> obs(int64_t slot) const { return Rows(obs_, slot, obs_dim_); }
  std::span<const float> action(int64_t slot) const { return Rows(action_, slot, act_dim_); }
  std::span<const float> reward(int64_t slot) const { return Rows(reward_, slot, 1); }
  std::span<const float> next_obs(int64_t slot) const { return Rows(next_obs_, slot, obs_dim_); }

 private:
  std::span<const float> Rows(const std::vector<float>& v, int64_t slot, int width) const {
    return {v.data() + slot * max_length_ * width, static_cast<size_t>(length_[slot] * width)};
  }

  int64_t capacity_, max_length_;
  int obs_dim_, act_dim_;
  int64_t size_ = 0, next_ = 0, total_ = 0;
  std::vector<float> obs_, action_, reward_, next_obs_;  // (capacity x max_length x dim)
  std::vector<int64_t> length_;                          // (capacity)
  std::vector<uint8_t> terminated_;                      // (capacity)
};

}  // namespace apb::rl
