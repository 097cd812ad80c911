#include "rl/algos/maml_inner.h"

#include <algorithm>

namespace apb::rl {
namespace {

void Grow(std::vector<float>& v, size_t n) {
  if (v.size() != n) v.assign(n, 0.0f);
}

}  // namespace

double Adapt(const InnerStep& s, std::span<const float> x, const PgBatch& train,
             InnerScratch& scratch, std::span<float> x_out) {
  const size_t n = x.size();
  Grow(scratch.a, n);
  const double loss = s.policy->PgGradient(x, train, scratch.ws, scratch.a, s.mask);
  for (size_t i = 0; i < n; ++i) x_out[i] = x[i] - s.lr * s.mask[i] * scratch.a[i];
  return loss;
}

void BackThroughInner(const InnerStep& s, const MamlPolicyPoint& at, std::span<const float> x,
                      const PgBatch& train, std::span<const float> u, InnerScratch& scratch,
                      std::span<float> out) {
  const size_t n = x.size();
  if (s.first_order) {
    std::copy(u.begin(), u.end(), out.begin());
    return;
  }
  Grow(scratch.a, n);
  Grow(scratch.b, n);
  for (size_t i = 0; i < n; ++i) scratch.a[i] = s.mask[i] * u[i];
  s.policy->PgHessianVector(at, x, train, scratch.a, scratch.ws, scratch.b);
  for (size_t i = 0; i < n; ++i) out[i] = u[i] - s.lr * scratch.b[i];
}

void ForwardThroughInner(const InnerStep& s, const MamlPolicyPoint& at, std::span<const float> x,
                         const PgBatch& train, std::span<const float> v, InnerScratch& scratch,
                         std::span<float> out) {
  const size_t n = x.size();
  if (s.first_order) {
    std::copy(v.begin(), v.end(), out.begin());
    return;
  }
  Grow(scratch.b, n);
  s.policy->PgHessianVector(at, x, train, v, scratch.ws, scratch.b, s.mask);
  for (size_t i = 0; i < n; ++i) out[i] = v[i] - s.lr * s.mask[i] * scratch.b[i];
}

}  // namespace apb::rl
