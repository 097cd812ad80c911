#include "nn/activation.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace apb::nn {
namespace {

using Vec = Eigen::Map<Eigen::ArrayXf>;
using ConstVec = Eigen::Map<const Eigen::ArrayXf>;
constexpr int64_t kChunk = 1 << 14;

// Elementwise work: any split gives the same bits, so chunking is free to follow threads.
template <class Fn>
void ForChunks(int64_t count, Exec exec, Fn&& fn) {
  if (exec == Exec::kSerial || count <= kChunk) return fn(int64_t{0}, count);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, count, kChunk),
                    [&](const tbb::blocked_range<int64_t>& r) { fn(r.begin(), r.size()); });
}

// The exp-based activations run as plain scalar loops over libm: Eigen's packet exp and its
// scalar tail round differently, so an Eigen expression would give bits that depend on where a
// chunk starts, i.e. on the thread split.
void ExpBasedForward(Activation act, int64_t n, float* __restrict y) {
  switch (act) {
    case Activation::kSigmoid:
      for (int64_t i = 0; i < n; ++i) y[i] = 1.0f / (1.0f + std::exp(-y[i]));
      break;
    case Activation::kSoftplus:  // log(1 + e^z) = max(z, 0) + log1p(e^-|z|), no overflow
      for (int64_t i = 0; i < n; ++i)
        y[i] = std::max(y[i], 0.0f) + std::log1p(std::exp(-std::abs(y[i])));
      break;
    case Activation::kExp:
      for (int64_t i = 0; i < n; ++i) y[i] = std::exp(y[i]);
      break;
    default: APB_CHECK(false);
  }
}

}  // namespace

void ActivationForward(Activation act, int64_t count, float* y, Exec exec) {
  if (act == Activation::kNone) return;
  ForChunks(count, exec, [&](int64_t i0, int64_t n) {
    Vec v(y + i0, n);
    switch (act) {
      case Activation::kRelu: v = v.max(0.0f); break;
      case Activation::kTanh: v = v.tanh(); break;
      default: ExpBasedForward(act, n, y + i0); break;
    }
  });
}

void ActivationBackward(Activation act, int64_t count, const float* y, const float* d_y,
                        float* d_z, Exec exec) {
  if (act == Activation::kNone && d_z == d_y) return;
  ForChunks(count, exec, [&](int64_t i0, int64_t n) {
    ConstVec out(y + i0, n), dy(d_y + i0, n);
    Vec dz(d_z + i0, n);
    switch (act) {
      case Activation::kNone: dz = dy; break;
      case Activation::kRelu: dz = (out > 0.0f).select(dy, 0.0f); break;
      case Activation::kTanh: dz = dy * (1.0f - out * out); break;
      case Activation::kSigmoid: dz = dy * out * (1.0f - out); break;
      case Activation::kSoftplus:  // sigmoid(z) = 1 - e^-y, as -expm1(-y): exact for small y
        for (int64_t i = 0; i < n; ++i) dz[i] = dy[i] * -std::expm1(-out[i]);
        break;
      case Activation::kExp: dz = dy * out; break;
    }
  });
}

const char* ActivationName(Activation act) {
  switch (act) {
    case Activation::kNone: return "none";
    case Activation::kRelu: return "relu";
    case Activation::kTanh: return "tanh";
    case Activation::kSigmoid: return "sigmoid";
    case Activation::kSoftplus: return "softplus";
    case Activation::kExp: return "exp";
  }
  return "?";
}

}  // namespace apb::nn
