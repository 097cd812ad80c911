#include "rl/param_noise.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace apb::rl {

void ParamNoiseConfig::Validate() const { ValidateFields(*this, "param noise"); }

ParamNoise::ParamNoise(const ParamNoiseConfig& config, const nn::ApbPolicy& policy)
    : config_(config),
      group_(GroupByName(policy.params(), config.group)),
      num_tasks_(policy.config().num_tasks),
      sigma_(num_tasks_, config.sigma) {
  config_.Validate();
  if (!GroupIsPerTask(policy.params(), group_, num_tasks_))
    throw Error("param noise: group '" + config_.group + "' is shared by all tasks; perturb a "
                "per-task group (adapters)");
}

void ParamNoise::Perturb(int task, const nn::ApbPolicy& learning, Rng& rng,
                         nn::ApbPolicy* acting) const {
  const auto src = learning.params().values();
  auto dst = acting->params().values();
  APB_CHECK(src.size() == dst.size());
  // the task's part of every group, then noise on the chosen one
  for (int g = 0; g < static_cast<int>(learning.params().groups().size()); ++g) {
    const std::vector<SliceRange> slices =
        GroupIsPerTask(learning.params(), g, num_tasks_)
            ? TaskSlices(learning.params(), g, num_tasks_, task)
            : TaskSlices(learning.params(), g, 1, 0);  // shared by all tasks: copy whole
    for (const SliceRange& s : slices) {
      std::copy_n(src.begin() + s.offset, s.size, dst.begin() + s.offset);
      if (g != group_) continue;
      for (int64_t i = 0; i < s.size; ++i)
        dst[s.offset + i] += static_cast<float>(sigma_[task] * rng.Normal());
    }
  }
}

void ParamNoise::Adapt(nn::ConstMatrixView clean, nn::ConstMatrixView perturbed,
                       int64_t rows_per_task) {
  nn::CheckShape("ParamNoise::Adapt perturbed", perturbed, clean.rows, clean.cols);
  for (int k = 0; k < num_tasks_; ++k) {
    double sq = 0.0;
    const int64_t begin = k * rows_per_task * clean.cols, n = rows_per_task * clean.cols;
    for (int64_t i = begin; i < begin + n; ++i) {
      const double d = static_cast<double>(perturbed.data[i]) - clean.data[i];
      sq += d * d;
    }
    const double distance = std::sqrt(sq / std::max<int64_t>(n, 1));
    sigma_[k] = distance > config_.target_distance ? sigma_[k] / config_.adapt_factor
                                                   : sigma_[k] * config_.adapt_factor;
  }
}

}  // namespace apb::rl
