#include "nn/lr_schedule.h"

#include <algorithm>
#include <string>

#include "common/error.h"

namespace apb::nn {

float LinearWarmupLr(float base_lr, int64_t step, int64_t warmup_steps) {
  if (warmup_steps < 0 || step < 0) {
    throw Error("nn: LinearWarmupLr needs step >= 0 and warmup_steps >= 0, got step " +
                std::to_string(step) + ", warmup_steps " + std::to_string(warmup_steps));
  }
  if (warmup_steps == 0) return base_lr;
  const double factor = std::min(double(step + 1) / double(warmup_steps), 1.0);
  return static_cast<float>(base_lr * factor);
}

float LinearDecayLr(float base_lr, int64_t step, int64_t total_steps) {
  if (total_steps <= 0 || step < 0) {
    throw Error("nn: LinearDecayLr needs step >= 0 and total_steps > 0, got step " +
                std::to_string(step) + ", total_steps " + std::to_string(total_steps));
  }
  const double factor = std::max(1.0 - double(step) / double(total_steps), 0.0);
  return static_cast<float>(base_lr * factor);
}

}  // namespace apb::nn
