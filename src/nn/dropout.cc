#include "nn/dropout.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <string>

#include "common/rng.h"

namespace apb::nn {
namespace {
constexpr int64_t kRowGrain = 16;
constexpr int64_t kGrain = 1 << 14;
}  // namespace

void DropoutConfig::Validate() const {
  if (!(p >= 0.0f && p < 1.0f)) {
    throw Error("nn: dropout probability must be in [0, 1), got " + std::to_string(p));
  }
}

uint64_t DropoutSeed(uint64_t seed, uint64_t step, uint64_t site) {
  uint64_t x = seed;
  uint64_t h = SplitMix64(x);
  x = h ^ step;
  h = SplitMix64(x);
  x = h ^ site;
  return SplitMix64(x);
}

void DropoutForward(const DropoutConfig& config, uint64_t seed, ConstMatrixView x, MatrixView y,
                    MatrixView keep) {
  CheckShape("Dropout y", y, x.rows, x.cols);
  config.Validate();
  if (!config.active()) {
    if (y.data != x.data) std::copy_n(x.data, x.rows * x.cols, y.data);
    return;
  }
  CheckShape("Dropout keep", keep, x.rows, x.cols);
  const float scale = 1.0f / (1.0f - config.p);
  // an element drops when its 32-bit draw is below p * 2^32; one 64-bit draw serves two
  const auto threshold = static_cast<uint32_t>(double(config.p) * 4294967296.0);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, x.rows, kRowGrain), [&](const auto& range) {
    for (int64_t r = range.begin(); r < range.end(); ++r) {
      Rng rng(seed, static_cast<uint64_t>(r));
      const float* xr = x.Row(r);
      float* yr = y.Row(r);
      float* kr = keep.Row(r);
      for (int64_t j = 0; j < x.cols; j += 2) {
        const uint64_t bits = rng.NextU64();
        kr[j] = static_cast<uint32_t>(bits) < threshold ? 0.0f : scale;
        yr[j] = xr[j] * kr[j];
        if (j + 1 == x.cols) break;
        kr[j + 1] = static_cast<uint32_t>(bits >> 32) < threshold ? 0.0f : scale;
        yr[j + 1] = xr[j + 1] * kr[j + 1];
      }
    }
  });
}

void DropoutBackward(const DropoutConfig& config, int64_t count, const float* keep,
                     const float* d_y, float* d_x) {
  if (!config.active()) {
    if (d_x != d_y) std::copy_n(d_y, count, d_x);
    return;
  }
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, count, kGrain), [&](const auto& range) {
    for (int64_t i = range.begin(); i < range.end(); ++i) d_x[i] = d_y[i] * keep[i];
  });
}

}  // namespace apb::nn
