#include "rl/replay_buffer.h"

#include <algorithm>
#include <string>

#include <oneapi/tbb/parallel_for.h>

#include "common/error.h"
#include "rl/checkpoint_io.h"

namespace apb::rl {

ReplayBuffer::ReplayBuffer(int64_t capacity, int obs_dim, int act_dim)
    : capacity_(capacity), obs_dim_(obs_dim), act_dim_(act_dim) {
  if (capacity < 1) throw Error("replay buffer capacity must be >= 1");
  if (obs_dim < 1 || act_dim < 1) throw Error("replay buffer dimensions must be >= 1");
  obs_.resize(static_cast<size_t>(capacity) * obs_dim);
  next_obs_.resize(obs_.size());
  action_.resize(static_cast<size_t>(capacity) * act_dim);
  reward_.resize(capacity);
  terminated_.resize(capacity);
  truncated_.resize(capacity);
}

void ReplayBuffer::Add(std::span<const float> obs, std::span<const float> action, float reward,
                       std::span<const float> next_obs, bool terminated, bool truncated) {
  APB_CHECK(obs.size() == static_cast<size_t>(obs_dim_));
  APB_CHECK(next_obs.size() == static_cast<size_t>(obs_dim_));
  APB_CHECK(action.size() == static_cast<size_t>(act_dim_));
  const size_t i = static_cast<size_t>(next_);
  std::copy(obs.begin(), obs.end(), obs_.begin() + i * obs_dim_);
  std::copy(next_obs.begin(), next_obs.end(), next_obs_.begin() + i * obs_dim_);
  std::copy(action.begin(), action.end(), action_.begin() + i * act_dim_);
  reward_[i] = reward;
  terminated_[i] = terminated;
  truncated_[i] = truncated;
  next_ = (next_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
  ++total_added_;
}

void ReplayBuffer::Restore(int64_t size, int64_t next, int64_t total_added,
                           std::span<const float> obs, std::span<const float> action,
                           std::span<const float> reward, std::span<const float> next_obs,
                           std::span<const uint8_t> terminated,
                           std::span<const uint8_t> truncated) {
  const bool cursor_ok = size >= 0 && size <= capacity_ && next >= 0 && next < capacity_ &&
                         (size == capacity_ || next == size) && total_added >= size;
  if (!cursor_ok) {
    throw Error("replay buffer restore: size " + std::to_string(size) + ", next " +
                std::to_string(next) + ", total " + std::to_string(total_added) +
                " are not a valid state of a ring of capacity " + std::to_string(capacity_));
  }
  const size_t n = static_cast<size_t>(size);
  if (obs.size() != n * obs_dim_ || next_obs.size() != n * obs_dim_ ||
      action.size() != n * act_dim_ || reward.size() != n || terminated.size() != n ||
      truncated.size() != n) {
    throw Error("replay buffer restore: arrays do not hold " + std::to_string(size) +
                " transitions of obs_dim " + std::to_string(obs_dim_) + ", act_dim " +
                std::to_string(act_dim_));
  }
  std::copy(obs.begin(), obs.end(), obs_.begin());
  std::copy(next_obs.begin(), next_obs.end(), next_obs_.begin());
  std::copy(action.begin(), action.end(), action_.begin());
  std::copy(reward.begin(), reward.end(), reward_.begin());
  std::copy(terminated.begin(), terminated.end(), terminated_.begin());
  std::copy(truncated.begin(), truncated.end(), truncated_.begin());
  size_ = size;
  next_ = next;
  total_added_ = total_added;
}

void ReplayBuffer::Sample(int batch, Rng& rng, float* obs, float* action, float* reward,
                          float* next_obs, float* not_terminated) const {
  APB_CHECK(size_ > 0);
  for (int r = 0; r < batch; ++r) {
    const size_t i = static_cast<size_t>(rng.Below(static_cast<uint64_t>(size_)));
    std::copy_n(obs_.begin() + i * obs_dim_, obs_dim_, obs + static_cast<size_t>(r) * obs_dim_);
    std::copy_n(next_obs_.begin() + i * obs_dim_, obs_dim_,
                next_obs + static_cast<size_t>(r) * obs_dim_);
    std::copy_n(action_.begin() + i * act_dim_, act_dim_,
                action + static_cast<size_t>(r) * act_dim_);
    reward[r] = reward_[i];
    not_terminated[r] = terminated_[i] ? 0.0f : 1.0f;
  }
}

StackedBatch::StackedBatch(int num_tasks, int batch, int obs_dim, int act_dim)
    : num_tasks(num_tasks), batch(batch), obs_dim(obs_dim), act_dim(act_dim) {
  const size_t rows = static_cast<size_t>(num_tasks) * batch;
  obs.resize(rows * obs_dim);
  next_obs.resize(rows * obs_dim);
  action.resize(rows * act_dim);
  reward.resize(rows);
  not_terminated.resize(rows);
}

MultiTaskReplay::MultiTaskReplay(int num_tasks, int64_t capacity, int obs_dim, int act_dim) {
  if (num_tasks < 1) throw Error("MultiTaskReplay: num_tasks must be >= 1");
  buffers_.reserve(num_tasks);
  for (int k = 0; k < num_tasks; ++k) buffers_.emplace_back(capacity, obs_dim, act_dim);
}

void MultiTaskReplay::AddRows(std::span<const float> obs, std::span<const float> action,
                              std::span<const float> reward, std::span<const float> next_obs,
                              std::span<const uint8_t> terminated,
                              std::span<const uint8_t> truncated) {
  const size_t t = buffers_.size();
  const size_t od = buffers_[0].obs_dim(), ad = buffers_[0].act_dim();
  APB_CHECK(obs.size() == t * od && next_obs.size() == t * od && action.size() == t * ad);
  APB_CHECK(reward.size() == t && terminated.size() == t && truncated.size() == t);
  for (size_t k = 0; k < t; ++k)
    buffers_[k].Add(obs.subspan(k * od, od), action.subspan(k * ad, ad), reward[k],
                    next_obs.subspan(k * od, od), terminated[k], truncated[k]);
}

void MultiTaskReplay::SampleStacked(std::span<Rng> rngs, StackedBatch* out) const {
  APB_CHECK(out->num_tasks == num_tasks() && rngs.size() == buffers_.size());
  APB_CHECK(out->obs_dim == buffers_[0].obs_dim() && out->act_dim == buffers_[0].act_dim());
  const size_t b = out->batch, od = out->obs_dim, ad = out->act_dim;
  tbb::parallel_for(0, num_tasks(), [&](int k) {
    const size_t row = k * b;
    buffers_[k].Sample(static_cast<int>(b), rngs[k], &out->obs[row * od], &out->action[row * ad],
                       &out->reward[row], &out->next_obs[row * od], &out->not_terminated[row]);
  });
}

void MultiTaskReplay::Save(h5::File& f, const std::string& group) const {
  for (int k = 0; k < num_tasks(); ++k) {
    const ReplayBuffer& b = buffers_[k];
    const std::string g = group + "/" + std::to_string(k);
    const size_t rows = static_cast<size_t>(b.size());
    const hsize_t hr = rows, ds = b.obs_dim(), da = b.act_dim();
    WriteVector(f, g + "/cursor", std::vector<int64_t>{b.size(), b.next_index(), b.total_added()});
    f.Write<float>(g + "/obs", b.obs().first(rows * ds), {hr, ds});
    f.Write<float>(g + "/action", b.action().first(rows * da), {hr, da});
    f.Write<float>(g + "/reward", b.reward().first(rows), {hr});
    f.Write<float>(g + "/next_obs", b.next_obs().first(rows * ds), {hr, ds});
    f.Write<uint8_t>(g + "/terminated", b.terminated().first(rows), {hr});
    f.Write<uint8_t>(g + "/truncated", b.truncated().first(rows), {hr});
  }
  storage::MarkLearnerGroups(f, group);  // children named by learner
}

void MultiTaskReplay::Load(const h5::File& f, const std::string& group) {
  struct Rows {
    std::vector<int64_t> cursor;
    std::vector<float> obs, action, reward, next_obs;
    std::vector<uint8_t> terminated, truncated;
  };
  std::vector<Rows> all(num_tasks());
  for (int k = 0; k < num_tasks(); ++k) {
    const ReplayBuffer& b = buffers_[k];
    const std::string g = group + "/" + std::to_string(k);
    Rows& r = all[k];
    r.cursor = ReadVector<int64_t>(f, g + "/cursor", {3});
    if (r.cursor[0] < 0 || r.cursor[0] > b.capacity())
      f.Fail(g + "/cursor", "size " + std::to_string(r.cursor[0]) + " outside the buffer's capacity");
    const hsize_t rows = r.cursor[0], ds = b.obs_dim(), da = b.act_dim();
    r.obs = ReadVector<float>(f, g + "/obs", {rows, ds});
    r.action = ReadVector<float>(f, g + "/action", {rows, da});
    r.reward = ReadVector<float>(f, g + "/reward", {rows});
    r.next_obs = ReadVector<float>(f, g + "/next_obs", {rows, ds});
    r.terminated = ReadVector<uint8_t>(f, g + "/terminated", {rows});
    r.truncated = ReadVector<uint8_t>(f, g + "/truncated", {rows});
  }
  for (int k = 0; k < num_tasks(); ++k) {
    Rows& r = all[k];
    buffers_[k].Restore(r.cursor[0], r.cursor[1], r.cursor[2], r.obs, r.action, r.reward,
                        r.next_obs, r.terminated, r.truncated);
  }
}

}  // namespace apb::rl
