#include "nn/flat_ops.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdint>
#include <string>

#include "common/error.h"

namespace apb::nn {
namespace {

constexpr int kLanes = 8;
constexpr int64_t kGrain = 1 << 15;

void CheckSizes(const char* op, size_t a, size_t b) {
  if (a != b) {
    throw Error(std::string("nn: ") + op + " of vectors of sizes " + std::to_string(a) + " and " +
                std::to_string(b));
  }
}

// Lane l sums elements i = l (mod 8) in index order; lanes are then added 0..7. The order is
// fixed by the length alone.
double LaneDot(const float* __restrict x, const float* __restrict y, int64_t n) {
  double lane[kLanes] = {};
  const int64_t full = n / kLanes * kLanes;
  for (int64_t i = 0; i < full; i += kLanes)
    for (int l = 0; l < kLanes; ++l) lane[l] += double(x[i + l]) * double(y[i + l]);
  for (int64_t i = full; i < n; ++i) lane[i - full] += double(x[i]) * double(y[i]);
  double sum = 0;
  for (double v : lane) sum += v;
  return sum;
}

template <class Fn>
void ForRanges(int64_t n, Fn&& fn) {
  if (n <= kGrain) return fn(int64_t{0}, n);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, n, kGrain),
                    [&](const tbb::blocked_range<int64_t>& r) { fn(r.begin(), r.end()); });
}

}  // namespace

double Dot(std::span<const float> x, std::span<const float> y) {
  CheckSizes("Dot", x.size(), y.size());
  return LaneDot(x.data(), y.data(), static_cast<int64_t>(x.size()));
}

double Norm(std::span<const float> x) {
  return std::sqrt(LaneDot(x.data(), x.data(), static_cast<int64_t>(x.size())));
}

void Axpy(float a, std::span<const float> x, std::span<float> y) {
  CheckSizes("Axpy", x.size(), y.size());
  const float* xs = x.data();
  float* ys = y.data();
  ForRanges(static_cast<int64_t>(x.size()), [xs, ys, a](int64_t b, int64_t e) {
    const float* __restrict from = xs;
    float* __restrict to = ys;
    for (int64_t i = b; i < e; ++i) to[i] += a * from[i];
  });
}

void Scale(float a, std::span<float> x) {
  float* xs = x.data();
  ForRanges(static_cast<int64_t>(x.size()), [xs, a](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) xs[i] *= a;
  });
}

}  // namespace apb::nn
