#include "nn/adam.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace apb::nn {
namespace {

// One contiguous range of the update. Values and restrict pointers (no captured references a
// store could alias) let the compiler vectorise it; with -fno-math-errno sqrt has no branch.
void AdamRange(int64_t n, float b1, float b2, float eps, float step_size, float sqrt_bias2,
               const float* __restrict g, float* __restrict m, float* __restrict v,
               float* __restrict p) {
  for (int64_t i = 0; i < n; ++i) {
    m[i] = b1 * m[i] + (1.0f - b1) * g[i];
    v[i] = b2 * v[i] + (1.0f - b2) * g[i] * g[i];
    p[i] -= step_size * m[i] / (std::sqrt(v[i]) / sqrt_bias2 + eps);
  }
}

// AdamRange with torch.optim.AdamW's decoupled decay p *= decay_factor first; a loop of its own
// so that decay 0 keeps the Adam loop above untouched.
void AdamWRange(int64_t n, float b1, float b2, float eps, float step_size, float sqrt_bias2,
                float decay_factor, const float* __restrict g, float* __restrict m,
                float* __restrict v, float* __restrict p) {
  for (int64_t i = 0; i < n; ++i) {
    p[i] *= decay_factor;
    m[i] = b1 * m[i] + (1.0f - b1) * g[i];
    v[i] = b2 * v[i] + (1.0f - b2) * g[i] * g[i];
    p[i] -= step_size * m[i] / (std::sqrt(v[i]) / sqrt_bias2 + eps);
  }
}

}  // namespace

void AdamConfig::Validate() const {
  if (!(learning_rate >= 0.0f)) throw Error("nn: AdamConfig.learning_rate must be >= 0");
  if (!(beta1 >= 0.0f && beta1 < 1.0f)) throw Error("nn: AdamConfig.beta1 must be in [0, 1)");
  if (!(beta2 >= 0.0f && beta2 < 1.0f)) throw Error("nn: AdamConfig.beta2 must be in [0, 1)");
  if (!(eps > 0.0f)) throw Error("nn: AdamConfig.eps must be positive");
  if (!(weight_decay >= 0.0f)) throw Error("nn: AdamConfig.weight_decay must be >= 0");
}

Adam::Adam(const ParamSet& params, const AdamConfig& config)
    : config_(config),
      m_(params.size(), 0.0f),
      v_(params.size(), 0.0f),
      lr_(params.groups().size(), config.learning_rate),
      decay_(params.groups().size(), config.weight_decay),
      steps_(params.groups().size(), 0) {
  config.Validate();
  APB_CHECK(params.allocated());
  for (const GroupInfo& g : params.groups()) ranges_.emplace_back(g.begin, g.end);
  task_ranges_.resize(ranges_.size());
  task_steps_.resize(ranges_.size());
}

namespace {

// The constants of step t: lr / (1 - b1^t) and sqrt(1 - b2^t).
std::pair<float, float> BiasCorrection(float lr, float b1, float b2, int64_t t) {
  const double bias1 = 1.0 - std::pow(static_cast<double>(b1), static_cast<double>(t));
  const double bias2 = 1.0 - std::pow(static_cast<double>(b2), static_cast<double>(t));
  return {static_cast<float>(lr / bias1), static_cast<float>(std::sqrt(bias2))};
}

}  // namespace

void Adam::Step(ParamSet& params) {
  APB_CHECK(params.size() == size());
  const float b1 = config_.beta1, b2 = config_.beta2, eps = config_.eps;
  float* p = params.values().data();
  const float* g = params.grads().data();
  float* m = m_.data();
  float* v = v_.data();
  for (size_t gi = 0; gi < params.groups().size(); ++gi) {
    const GroupInfo& group = params.groups()[gi];
    if (group.frozen) continue;
    const int64_t t = ++steps_[gi];
    const float decay = decay_[gi];
    // torch computes 1 - lr * decay in double and multiplies by it in float
    const float decay_factor = static_cast<float>(1.0 - double(lr_[gi]) * double(decay));
    // p -= (lr / (1 - b1^t)) * m / (sqrt(v) / sqrt(1 - b2^t) + eps), as torch.optim.Adam;
    // elementwise, so any split gives the same bits
    auto update = [&](int64_t begin, int64_t end, float step_size, float sqrt_bias2) {
      if (decay == 0.0f) {
        AdamRange(end - begin, b1, b2, eps, step_size, sqrt_bias2, g + begin, m + begin,
                  v + begin, p + begin);
      } else {
        AdamWRange(end - begin, b1, b2, eps, step_size, sqrt_bias2, decay_factor, g + begin,
                   m + begin, v + begin, p + begin);
      }
    };
    if (!task_ranges_[gi].empty()) {  // every task with its own count
      const int num_tasks = static_cast<int>(task_ranges_[gi].size());
      tbb::parallel_for(0, num_tasks, [&](int k) {
        const auto [step_size, sqrt_bias2] =
            BiasCorrection(lr_[gi], b1, b2, ++task_steps_[gi][k]);
        for (const auto& [begin, end] : task_ranges_[gi][k])
          update(begin, end, step_size, sqrt_bias2);
      });
      continue;
    }
    const auto [step_size, sqrt_bias2] = BiasCorrection(lr_[gi], b1, b2, t);
    tbb::parallel_for(tbb::blocked_range<int64_t>(group.begin, group.end, 1 << 14),
                      [&](const tbb::blocked_range<int64_t>& r) {
                        update(r.begin(), r.end(), step_size, sqrt_bias2);
                      });
  }
}

void Adam::SetTaskRanges(int group, std::vector<std::vector<Range>> task_ranges) {
  const auto [begin, end] = ranges_.at(group);
  std::vector<uint8_t> covered(end - begin, 0);
  for (const auto& task : task_ranges)
    for (const auto& [b, e] : task) {
      if (b < begin || e > end || b > e) throw Error("nn: Adam task range outside its group");
      for (int64_t i = b; i < e; ++i) {
        if (covered[i - begin]) throw Error("nn: Adam task ranges overlap");
        covered[i - begin] = 1;
      }
    }
  task_steps_[group].assign(task_ranges.size(), steps_[group]);
  task_ranges_[group] = std::move(task_ranges);
}

void Adam::ResetTask(int group, int task) {
  APB_CHECK(!task_ranges_.at(group).empty());
  for (const auto& [b, e] : task_ranges_[group].at(task)) {
    std::fill(m_.begin() + b, m_.begin() + e, 0.0f);
    std::fill(v_.begin() + b, v_.begin() + e, 0.0f);
  }
  task_steps_[group][task] = 0;
}

void Adam::set_task_steps(int group, std::span<const int64_t> steps) {
  if (steps.size() != task_steps_.at(group).size())
    throw Error("nn: Adam task step counts of another number of tasks");
  task_steps_[group].assign(steps.begin(), steps.end());
}

void Adam::SetWeightDecay(int group, float decay) {
  if (!(decay >= 0.0f)) {
    throw Error("nn: Adam weight decay of group " + std::to_string(group) + " must be >= 0");
  }
  decay_.at(group) = decay;
}

void Adam::ResetGroup(int group) {
  const auto [begin, end] = ranges_.at(group);
  std::fill(m_.begin() + begin, m_.begin() + end, 0.0f);
  std::fill(v_.begin() + begin, v_.begin() + end, 0.0f);
  steps_[group] = 0;
  std::fill(task_steps_[group].begin(), task_steps_[group].end(), 0);
}

}  // namespace apb::nn
