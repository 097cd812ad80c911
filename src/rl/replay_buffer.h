// Replay buffers: one ring per task, structure of arrays, with terminated and truncated stored
// apart (targets bootstrap through truncation and stop at termination). MultiTaskReplay samples
// all T tasks' minibatches into one stacked batch, rows grouped by task.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

class ReplayBuffer {
 public:
  ReplayBuffer(int64_t capacity, int obs_dim, int act_dim);

  // Appends one transition, overwriting the oldest once full.
  void Add(std::span<const float> obs, std::span<const float> action, float reward,
           std::span<const float> next_obs, bool terminated, bool truncated);

  // Writes `batch` transitions drawn uniformly (with replacement) into the given rows:
  // obs, next_obs (batch x obs_dim), action (batch x act_dim), reward, not_terminated (batch).
  // not_terminated = 0 only for true terminations: the TD target's bootstrap mask.
  void Sample(int batch, Rng& rng, float* obs, float* action, float* reward, float* next_obs,
              float* not_terminated) const;

  int64_t size() const { return size_; }
  int64_t capacity() const { return capacity_; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  int64_t total_added() const { return total_added_; }

  // Raw storage, oldest-to-newest order is (next_ - size_ ... next_ - 1) mod capacity.
  std::span<const float> obs() const { return obs_; }            // (capacity x obs_dim)
  std::span<const float> action() const { return action_; }      // (capacity x act_dim)
  std::span<const float> reward() const { return reward_; }      // (capacity)
  std::span<const float> next_obs() const { return next_obs_; }  // (capacity x obs_dim)
  std::span<const uint8_t> terminated() const { return terminated_; }  // (capacity)
  std::span<const uint8_t> truncated() const { return truncated_; }    // (capacity)
  int64_t next_index() const { return next_; }

  // Checkpoint restore: rows [0, size) of every array (as obs() etc. lay them out) and the
  // ring cursor. Throws, changing nothing, if the sizes or the cursor are inconsistent.
  void Restore(int64_t size, int64_t next, int64_t total_added, std::span<const float> obs,
               std::span<const float> action, std::span<const float> reward,
               std::span<const float> next_obs, std::span<const uint8_t> terminated,
               std::span<const uint8_t> truncated);

 private:
  int64_t capacity_;
  int obs_dim_, act_dim_;
  int64_t size_ = 0, next_ = 0, total_added_ = 0;
  std::vector<float> obs_, action_, reward_, next_obs_;
  std::vector<uint8_t> terminated_, truncated_;
};

// A stacked minibatch of T tasks x b rows, task k in rows [k*b, (k+1)*b).
struct StackedBatch {
  int num_tasks = 0, batch = 0, obs_dim = 0, act_dim = 0;
  std::vector<float> obs;             // (num_tasks*batch x obs_dim)
  std::vector<float> action;          // (num_tasks*batch x act_dim)
  std::vector<float> reward;          // (num_tasks*batch)
  std::vector<float> next_obs;        // (num_tasks*batch x obs_dim)
  std::vector<float> not_terminated;  // (num_tasks*batch)

  StackedBatch(int num_tasks, int batch, int obs_dim, int act_dim);
  int rows() const { return num_tasks * batch; }
};

class MultiTaskReplay {
 public:
  MultiTaskReplay(int num_tasks, int64_t capacity, int obs_dim, int act_dim);

  // Appends one transition per task from a lockstep batch step: row k of each matrix belongs
  // to task k. obs, next_obs: (num_tasks x obs_dim); action: (num_tasks x act_dim).
  void AddRows(std::span<const float> obs, std::span<const float> action,
               std::span<const float> reward, std::span<const float> next_obs,
               std::span<const uint8_t> terminated, std::span<const uint8_t> truncated);

  // Fills `out` with out.batch rows per task, task k drawing from rngs[k]; parallel over tasks,
  // identical for any thread count.
  void SampleStacked(std::span<Rng> rngs, StackedBatch* out) const;

  // Checkpoint state: the filled rows of every buffer and its cursor, task k in <group>/<k>/
  // ({cursor (3: size, next, total), obs, action, reward, next_obs, terminated, truncated}).
  // Load reads and checks every task's part before it changes any buffer.
  void Save(h5::File& f, const std::string& group) const;
  void Load(const h5::File& f, const std::string& group);

  int num_tasks() const { return static_cast<int>(buffers_.size()); }
  const ReplayBuffer& task(int k) const { return buffers_[k]; }
  ReplayBuffer& mutable_task(int k) { return buffers_[k]; }

 private:
  std::vector<ReplayBuffer> buffers_;
};

}  // namespace apb::rl
