#include "nn/layer_norm.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace apb::nn {
namespace {
constexpr int64_t kRowGrain = 32;  // rows per parallel chunk
constexpr int64_t kColChunk = 32;  // gain/bias columns per parallel chunk
constexpr int kLanes = 16;         // partial sums per row reduction

// sum over i < n of term(i) in a fixed order: kLanes interleaved partial sums (which the
// compiler can keep in one vector register without reassociating), then the lanes in order.
template <class Term>
float LaneSum(int64_t n, Term&& term) {
  float lanes[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= n; i += kLanes)
    for (int l = 0; l < kLanes; ++l) lanes[l] += term(i + l);
  for (; i < n; ++i) lanes[i % kLanes] += term(i);
  float sum = 0.0f;
  for (int l = 0; l < kLanes; ++l) sum += lanes[l];
  return sum;
}
}  // namespace

LayerNorm::LayerNorm(ParamSet& params, const std::string& name, int64_t dim, int group,
                     float eps)
    : params_(&params), dim_(dim), group_(group), eps_(eps) {
  if (dim <= 0) throw Error("nn: LayerNorm '" + name + "' needs a positive dim");
  weight_ = params.AddTensor(name + ".weight", {dim}, group);
  bias_ = params.AddTensor(name + ".bias", {dim}, group);
}

LayerNormCache LayerNorm::MakeCache(int64_t max_rows) const {
  LayerNormCache c;
  c.mean.resize(max_rows);
  c.rstd.resize(max_rows);
  return c;
}

void LayerNorm::InitDefault() {
  std::fill_n(Weight(), dim_, 1.0f);
  std::fill_n(Bias(), dim_, 0.0f);
}

void LayerNorm::CheckCache(int64_t rows, const LayerNormCache& cache) const {
  if (rows > cache.mean.size()) {
    throw Error("nn: LayerNorm row count " + std::to_string(rows) + " exceeds its cache capacity " +
                std::to_string(cache.mean.size()));
  }
}

void LayerNorm::Forward(ConstMatrixView x, MatrixView y, LayerNormCache& cache) const {
  CheckShape("LayerNorm x", x, x.rows, dim_);
  CheckShape("LayerNorm y", y, x.rows, dim_);
  CheckCache(x.rows, cache);
  const float* w = Weight();
  const float* b = Bias();
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, x.rows, kRowGrain), [&](const auto& range) {
    for (int64_t r = range.begin(); r < range.end(); ++r) {
      const float* xr = x.Row(r);
      float* yr = y.Row(r);
      const float mean = LaneSum(dim_, [&](int64_t i) { return xr[i]; }) / float(dim_);
      const float var =
          LaneSum(dim_, [&](int64_t i) { return (xr[i] - mean) * (xr[i] - mean); }) / float(dim_);
      const float rstd = 1.0f / std::sqrt(var + eps_);
      for (int64_t i = 0; i < dim_; ++i) yr[i] = (xr[i] - mean) * rstd * w[i] + b[i];
      cache.mean[r] = mean;
      cache.rstd[r] = rstd;
    }
  });
}

void LayerNorm::Backward(ConstMatrixView x, ConstMatrixView d_y, const LayerNormCache& cache,
                         MatrixView d_x) {
  const int64_t rows = x.rows;
  CheckShape("LayerNorm x", x, rows, dim_);
  CheckShape("LayerNorm d_y", d_y, rows, dim_);
  CheckShape("LayerNorm d_x", d_x, rows, dim_);
  CheckCache(rows, cache);
  const float* w = Weight();
  // d_x = rstd * (g - mean(g) - n * mean(g * n)), g = d_y * gain, n the normalised row
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, rows, kRowGrain), [&](const auto& range) {
    for (int64_t r = range.begin(); r < range.end(); ++r) {
      const float* xr = x.Row(r);
      const float* dyr = d_y.Row(r);
      const float mean = cache.mean[r], rstd = cache.rstd[r];
      const float g_mean = LaneSum(dim_, [&](int64_t i) { return dyr[i] * w[i]; }) / float(dim_);
      const float gn_mean =
          LaneSum(dim_, [&](int64_t i) { return dyr[i] * w[i] * ((xr[i] - mean) * rstd); }) /
          float(dim_);
      float* dxr = d_x.Row(r);
      for (int64_t i = 0; i < dim_; ++i) {
        const float n = (xr[i] - mean) * rstd;
        dxr[i] = rstd * (dyr[i] * w[i] - g_mean - n * gn_mean);
      }
    }
  });
  if (params_->frozen(group_)) return;
  float* d_w = params_->Grad(weight_);
  float* d_b = params_->Grad(bias_);
  // gain and bias: each column's rows summed in row order, whatever the split
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, dim_, kColChunk), [&](const auto& range) {
    float sw[kColChunk] = {}, sb[kColChunk] = {};
    const int64_t j0 = range.begin(), width = range.end() - j0;
    for (int64_t r = 0; r < rows; ++r) {
      const float* xr = x.Row(r);
      const float* dyr = d_y.Row(r);
      const float mean = cache.mean[r], rstd = cache.rstd[r];
      for (int64_t j = 0; j < width; ++j) {
        sw[j] += dyr[j0 + j] * (xr[j0 + j] - mean) * rstd;
        sb[j] += dyr[j0 + j];
      }
    }
    for (int64_t j = 0; j < width; ++j) {
      d_w[j0 + j] += sw[j];
      d_b[j0 + j] += sb[j];
    }
  });
}

}  // namespace apb::nn
