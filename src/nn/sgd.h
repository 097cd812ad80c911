// The plain gradient step w -= lr * g (torch.optim.SGD without momentum): MAML's inner-loop
// adaptation θ' = θ - α∇L (on a copy of θ the caller owns) and the test-time VPG steps of
// MAML/ANIL/CAVIA; CAVIA applies it to its context vector alone.
#pragma once

#include <span>

#include "nn/params.h"

namespace apb::nn {

// values (n) -= lr * grads (n); throws apb::Error unless the sizes match.
void SgdStep(float lr, std::span<const float> grads, std::span<float> values);

// The same step on every unfrozen group of `params`, from params.grads().
void SgdStep(float lr, ParamSet& params);

}  // namespace apb::nn
