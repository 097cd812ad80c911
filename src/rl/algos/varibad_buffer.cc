#include "rl/algos/varibad_buffer.h"

#include <algorithm>

#include "common/error.h"
#include "rl/checkpoint_io.h"

namespace apb::rl {

VaribadBuffer::VaribadBuffer(int64_t capacity, int64_t steps, int obs_dim, int act_dim)
    : capacity_(capacity), steps_(steps), obs_dim_(obs_dim), act_dim_(act_dim) {
  if (capacity < 1 || steps < 1) throw Error("varibad: buffer needs capacity and steps >= 1");
  obs_.resize(capacity * steps * obs_dim);
  next_obs_.resize(capacity * steps * obs_dim);
  action_.resize(capacity * steps * act_dim);
  reward_.resize(capacity * steps);
}

void VaribadBuffer::Add(const RolloutStore& rollout) {
  const RolloutShape s = rollout.shape();
  if (s.steps != steps_ || rollout.obs_dim() != obs_dim_ || rollout.act_dim() != act_dim_) {
    throw Error("varibad: buffer of " + std::to_string(steps_) + "-step trajectories given a " +
                std::to_string(s.steps) + "-step rollout");
  }
  for (int e = 0; e < s.num_envs; ++e) {
    const int64_t slot = next_;
    for (int64_t t = 0; t < steps_; ++t) {
      const int64_t src = t * s.num_envs + e, dst = slot * steps_ + t;
      std::copy_n(rollout.obs().data() + src * obs_dim_, obs_dim_, obs_.data() + dst * obs_dim_);
      std::copy_n(rollout.next_obs().data() + src * obs_dim_, obs_dim_,
                  next_obs_.data() + dst * obs_dim_);
      std::copy_n(rollout.action().data() + src * act_dim_, act_dim_,
                  action_.data() + dst * act_dim_);
      reward_[dst] = rollout.reward()[src];
    }
    next_ = (next_ + 1) % capacity_;
    size_ = std::min(size_ + 1, capacity_);
  }
}

void VaribadBuffer::Sample(int count, Rng& rng, TrajectoryBatch& out) const {
  if (size_ == 0) throw Error("varibad: sampling an empty VAE buffer");
  std::vector<int64_t> slots(count);
  for (int64_t& s : slots) s = static_cast<int64_t>(rng.Below(size_));
  Gather(slots, out);
}

void VaribadBuffer::Gather(std::span<const int64_t> slots, TrajectoryBatch& out) const {
  const int64_t b_count = static_cast<int64_t>(slots.size()), rows = steps_ * b_count;
  out.steps = steps_;
  out.batch = b_count;
  out.obs.resize(rows * obs_dim_);
  out.next_obs.resize(rows * obs_dim_);
  out.action.resize(rows * act_dim_);
  out.reward.resize(rows);
  for (int64_t b = 0; b < b_count; ++b) {
    APB_CHECK(slots[b] >= 0 && slots[b] < size_);
    for (int64_t t = 0; t < steps_; ++t) {
      const int64_t src = slots[b] * steps_ + t, dst = t * b_count + b;
      std::copy_n(obs_.data() + src * obs_dim_, obs_dim_, out.obs.data() + dst * obs_dim_);
      std::copy_n(next_obs_.data() + src * obs_dim_, obs_dim_,
                  out.next_obs.data() + dst * obs_dim_);
      std::copy_n(action_.data() + src * act_dim_, act_dim_, out.action.data() + dst * act_dim_);
      out.reward[dst] = reward_[src];
    }
  }
}

// Layout: <group>/{size,next} (1); <group>/{obs,next_obs,action,reward} (size*steps x dim),
// the slots [0, size) only.
void VaribadBuffer::Save(h5::File& f, const std::string& g) const {
  WriteVector(f, g + "/size", std::vector<int64_t>{size_});
  WriteVector(f, g + "/next", std::vector<int64_t>{next_});
  auto part = [&](const std::vector<float>& v, int dim) {
    return std::vector<float>(v.begin(), v.begin() + size_ * steps_ * dim);
  };
  const hsize_t rows = size_ * steps_;
  WriteVector(f, g + "/obs", part(obs_, obs_dim_), {rows, hsize_t(obs_dim_)});
  WriteVector(f, g + "/next_obs", part(next_obs_, obs_dim_), {rows, hsize_t(obs_dim_)});
  WriteVector(f, g + "/action", part(action_, act_dim_), {rows, hsize_t(act_dim_)});
  WriteVector(f, g + "/reward", part(reward_, 1), {rows});
}

void VaribadBuffer::Load(const h5::File& f, const std::string& g) {
  const int64_t size = ReadVector<int64_t>(f, g + "/size", {1})[0];
  const int64_t next = ReadVector<int64_t>(f, g + "/next", {1})[0];
  if (size < 0 || size > capacity_ || next < 0 || next >= capacity_) {
    f.Fail(g + "/size", "a VAE buffer of " + std::to_string(size) + " trajectories does not fit "
                        "this run's capacity " + std::to_string(capacity_));
  }
  const hsize_t rows = size * steps_;
  auto load = [&](const std::string& name, std::vector<float>& v, h5::Shape shape) {
    const auto data = ReadVector<float>(f, g + name, shape);
    std::copy(data.begin(), data.end(), v.begin());
  };
  load("/obs", obs_, {rows, hsize_t(obs_dim_)});
  load("/next_obs", next_obs_, {rows, hsize_t(obs_dim_)});
  load("/action", action_, {rows, hsize_t(act_dim_)});
  load("/reward", reward_, {rows});
  size_ = size;
  next_ = next;
}

}  // namespace apb::rl
