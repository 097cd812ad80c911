#include "nn/sgd.h"

#include <string>

#include "common/error.h"
#include "nn/flat_ops.h"

namespace apb::nn {

void SgdStep(float lr, std::span<const float> grads, std::span<float> values) {
  if (grads.size() != values.size()) {
    throw Error("nn: SgdStep of " + std::to_string(values.size()) + " values with " +
                std::to_string(grads.size()) + " gradients");
  }
  Axpy(-lr, grads, values);
}

void SgdStep(float lr, ParamSet& params) {
  for (int g = 0; g < static_cast<int>(params.groups().size()); ++g)
    if (!params.frozen(g)) Axpy(-lr, params.grads(g), params.values(g));
}

}  // namespace apb::nn
