#include "nn/grad_clip.h"

#include <cmath>
#include <string>

#include "common/error.h"
#include "nn/flat_ops.h"

namespace apb::nn {
namespace {

void CheckMaxNorm(float max_norm) {
  if (!(max_norm > 0.0f)) {
    throw Error("nn: ClipGradNorm max_norm must be positive, got " + std::to_string(max_norm));
  }
}

// torch's clip coefficient; 1 (no scaling) when the norm is within bounds or not finite.
float ClipCoefficient(float max_norm, double norm) {
  if (!std::isfinite(norm)) return 1.0f;
  const double coef = max_norm / (norm + 1e-6);
  return coef < 1.0 ? static_cast<float>(coef) : 1.0f;
}

template <class Fn>
void ForGroups(std::span<const int> groups, const ParamSet& params, Fn&& fn) {
  if (groups.empty()) {
    for (int g = 0; g < static_cast<int>(params.groups().size()); ++g)
      if (!params.frozen(g)) fn(g);
    return;
  }
  for (int g : groups) {
    if (g < 0 || g >= static_cast<int>(params.groups().size()))
      throw Error("nn: ClipGradNorm names unknown group " + std::to_string(g));
    fn(g);
  }
}

}  // namespace

double ClipGradNorm(float max_norm, std::span<float> grads) {
  CheckMaxNorm(max_norm);
  const double norm = Norm(grads);
  const float coef = ClipCoefficient(max_norm, norm);
  if (coef != 1.0f) Scale(coef, grads);
  return norm;
}

double GradNorm(std::span<const int> groups, const ParamSet& params) {
  double squares = 0;  // groups in the order given, each in slab order
  ForGroups(groups, params, [&](int g) {
    const std::span<const float> grad = params.grads(g);
    squares += Dot(grad, grad);
  });
  return std::sqrt(squares);
}

double ClipGradNorm(float max_norm, std::span<const int> groups, ParamSet& params) {
  CheckMaxNorm(max_norm);
  const double norm = GradNorm(groups, params);
  const float coef = ClipCoefficient(max_norm, norm);
  if (coef != 1.0f) ForGroups(groups, params, [&](int g) { Scale(coef, params.grads(g)); });
  return norm;
}

double ClipGradNorm(float max_norm, ParamSet& params) {
  return ClipGradNorm(max_norm, std::span<const int>{}, params);
}

}  // namespace apb::nn
