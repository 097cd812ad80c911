// The test protocol of the MAML family on one task (baselines.md §2.3; the OOD test of the
// APB paper's Figure 5): from the meta-trained θ (φ = 0), `test.steps` test-time gradient
// steps on the masked parameters, each on a fresh batch of `test.trajectories` trajectories
// collected by the on-policy loop with sampled actions, as the MAML papers report. The curve
// is the mean undiscounted return of every batch against the environment steps already spent
// on the task before it (k steps: k x trajectories x rollout_steps), the axis of APB's curves.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "rl/algos/maml.h"

namespace apb::rl {

struct MamlAdaptPoint {
  int64_t env_steps = 0;     // spent on the task before this batch
  double mean_return = 0.0;  // of this batch, after env_steps / batch steps gradient steps
};

std::vector<MamlAdaptPoint> AdaptOnTask(const MamlRunConfig& config,
                                        std::span<const float> theta, double param,
                                        uint64_t seed);

}  // namespace apb::rl
