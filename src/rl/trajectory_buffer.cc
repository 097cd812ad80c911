#include "rl/trajectory_buffer.h"

#include <algorithm>

#include "common/error.h"

namespace apb::rl {

TrajectoryBuffer::TrajectoryBuffer(int64_t capacity, int64_t max_length, int obs_dim,
                                   int act_dim)
    : capacity_(capacity), max_length_(max_length), obs_dim_(obs_dim), act_dim_(act_dim) {
  if (capacity < 1 || max_length < 1 || obs_dim < 1 || act_dim < 1)
    throw Error("trajectory buffer: capacity, max_length, obs_dim and act_dim must be >= 1");
  const size_t rows = static_cast<size_t>(capacity) * max_length;
  obs_.resize(rows * obs_dim);
  next_obs_.resize(rows * obs_dim);
  action_.resize(rows * act_dim);
  reward_.resize(rows);
  length_.assign(capacity, 0);
  terminated_.assign(capacity, 0);
}

int64_t TrajectoryBuffer::AddEpisodes(const RolloutStore& rollout) {
  if (rollout.obs_dim() != obs_dim_ || rollout.act_dim() != act_dim_)
    throw Error("trajectory buffer: a rollout of other observation or action widths");
  const int n = rollout.shape().num_envs;
  int64_t added = 0;
  for (const EpisodeSpan& ep : rollout.Episodes()) {
    if (!ep.complete || ep.length > max_length_) continue;
    const int64_t slot = next_;
    for (int64_t t = 0; t < ep.length; ++t) {
      const int64_t src = (ep.first_step + t) * n + ep.env, dst = slot * max_length_ + t;
      std::copy_n(rollout.obs().data() + src * obs_dim_, obs_dim_, obs_.data() + dst * obs_dim_);
      std::copy_n(rollout.next_obs().data() + src * obs_dim_, obs_dim_,
                  next_obs_.data() + dst * obs_dim_);
      std::copy_n(rollout.action().data() + src * act_dim_, act_dim_,
                  action_.data() + dst * act_dim_);
      reward_[dst] = rollout.reward()[src];
    }
    const int64_t last = (ep.first_step + ep.length - 1) * n + ep.env;
    length_[slot] = ep.length;
    terminated_[slot] = rollout.terminated()[last];
    next_ = (next_ + 1) % capacity_;
    size_ = std::min(size_ + 1, capacity_);
    ++total_;
    ++added;
  }
  return added;
}

int64_t TrajectoryBuffer::Slot(int64_t i) const {
  if (i < 0 || i >= size_) throw Error("trajectory buffer: episode index out of range");
  return (next_ - size_ + i + capacity_) % capacity_;
}

std::vector<int64_t> TrajectoryBuffer::SampleSlots(int count, Rng& rng) const {
  if (size_ == 0) throw Error("trajectory buffer: sampling from an empty buffer");
  std::vector<int64_t> slots(count);
  for (int64_t& s : slots) s = Slot(static_cast<int64_t>(rng.Below(static_cast<uint64_t>(size_))));
  return slots;
}

}  // namespace apb::rl
