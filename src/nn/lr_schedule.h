// Learning-rate schedules as pure functions of the optimiser's step count, so a resumed run
// recomputes them from Adam::step() and needs no state of its own. Meta-DT warms its AdamW up
// linearly; VariBAD's ant-goal configuration anneals its PPO learning rate linearly to zero.
// Use: adam.SetLearningRate(g, LinearWarmupLr(base, adam.step(g), warmup)) before each Step.
#pragma once

#include <cstdint>

namespace apb::nn {

// base_lr * min((step + 1) / warmup_steps, 1) for the 0-based step about to be taken: Meta-DT's
// LambdaLR(lambda s: min((s + 1) / warmup_steps, 1)). warmup_steps 0 means no warm-up; a
// negative warmup_steps or step throws apb::Error.
float LinearWarmupLr(float base_lr, int64_t step, int64_t warmup_steps);

// base_lr * (1 - step / total_steps), floored at 0 (torch's LambdaLR(lambda s: 1 - s / total));
// total_steps must be positive.
float LinearDecayLr(float base_lr, int64_t step, int64_t total_steps);

}  // namespace apb::nn
