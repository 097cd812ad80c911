// Adam (Kingma & Ba; PyTorch's update form) over one ParamSet, one flat loop per group, with a
// learning rate, a step count and a decoupled weight decay per group. A non-zero decay makes it
// AdamW (Loshchilov & Hutter; torch.optim.AdamW: p *= 1 - lr * decay before the Adam update), as
// Meta-DT trains its transformer; decay 0 runs the plain Adam loop, bit for bit. Frozen groups
// are skipped entirely: their values and moments stay bit-identical. Per-task Adam of stacked
// per-task weights is this same update: it is elementwise and all tasks step together.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "nn/params.h"

namespace apb::nn {

struct AdamConfig {
  float learning_rate = 3e-4f;  // default for every group
  float beta1 = 0.9f;
  float beta2 = 0.999f;
  float eps = 1e-8f;
  float weight_decay = 0.0f;  // decoupled (AdamW), default for every group; 0 is plain Adam
  void Validate() const;
};

class Adam {
 public:
  // Moments sized for `params` (allocated), zero.
  Adam(const ParamSet& params, const AdamConfig& config = {});

  void SetLearningRate(int group, float lr) { lr_.at(group) = lr; }
  float learning_rate(int group) const { return lr_.at(group); }
  // Throws apb::Error for a negative decay.
  void SetWeightDecay(int group, float decay);
  float weight_decay(int group) const { return decay_.at(group); }

  // One step on every unfrozen group from params.grads(); gradients are left as they are.
  void Step(ParamSet& params);
  // Zeroes one group's moments and step count (the adapter reset of apb.md §4).
  void ResetGroup(int group);

  // Gives `group` one step count per task: task k owns the slab ranges task_ranges[k], each
  // [offset, offset + size) (a stacked per-task group: the k-th block of every tensor;
  // rl/task_slices.h computes them). Every task steps when the group steps; ResetTask restarts
  // one task's moments and count, so a task reset while the other tasks train steps exactly
  // like a fresh optimiser (several lockstep learners, each with its own adapter resets).
  using Range = std::pair<int64_t, int64_t>;
  void SetTaskRanges(int group, std::vector<std::vector<Range>> task_ranges);
  void ResetTask(int group, int task);
  // (num_tasks) step counts of a group with task ranges; empty for other groups.
  std::span<const int64_t> task_steps(int group) const { return task_steps_.at(group); }
  void set_task_steps(int group, std::span<const int64_t> steps);

  const AdamConfig& config() const { return config_; }
  std::span<float> m() { return {m_.data(), m_.size()}; }  // (slab size) first moments
  std::span<float> v() { return {v_.data(), v_.size()}; }  // (slab size) second moments
  std::span<const float> m() const { return {m_.data(), m_.size()}; }
  std::span<const float> v() const { return {v_.data(), v_.size()}; }
  int64_t step(int group) const { return steps_.at(group); }
  void set_step(int group, int64_t step) { steps_.at(group) = step; }
  int64_t size() const { return static_cast<int64_t>(m_.size()); }

 private:
  AdamConfig config_;
  std::vector<float> m_, v_;     // (slab size)
  std::vector<float> lr_;        // (num_groups)
  std::vector<float> decay_;     // (num_groups)
  std::vector<int64_t> steps_;   // (num_groups)
  std::vector<std::pair<int64_t, int64_t>> ranges_;  // (num_groups) slab range of each group
  std::vector<std::vector<std::vector<Range>>> task_ranges_;  // (num_groups) per task, or empty
  std::vector<std::vector<int64_t>> task_steps_;              // (num_groups) per task, or empty
};

}  // namespace apb::nn
