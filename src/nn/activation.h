// Elementwise activations. Forward works in place on a layer's output; backward needs only that
// output (ReLU: y > 0; tanh: 1 - y^2; sigmoid: y (1 - y); softplus: 1 - exp(-y); exp: y), so
// caches keep one buffer per layer. Sigmoid gates GRUs (VariBAD, Meta-DT), softplus makes
// PEARL's encoder variances positive, exp turns log-stds into stds.
#pragma once

#include <cstdint>

#include "nn/tensor.h"

namespace apb::nn {

enum class Activation { kNone, kRelu, kTanh, kSigmoid, kSoftplus, kExp };

// y (count) = act(y), in place.
void ActivationForward(Activation act, int64_t count, float* y, Exec exec = Exec::kSerial);

// d_z (count) = d_y * act'(z), with act' expressed through the output y (count).
// d_y and d_z may alias.
void ActivationBackward(Activation act, int64_t count, const float* y, const float* d_y,
                        float* d_z, Exec exec = Exec::kSerial);

const char* ActivationName(Activation act);

}  // namespace apb::nn
