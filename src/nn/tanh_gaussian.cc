#include "nn/tanh_gaussian.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "nn/diag_gaussian.h"
#include "nn/row_blocks.h"

namespace apb::nn {
namespace {

constexpr float kHalfLog2Pi = 0.918938533f;  // log(2 pi) / 2
constexpr float kLog2 = 0.693147181f;

// log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), finite for every u.
float LogOneMinusTanhSquared(float u) {
  const float x = -2.0f * u;
  const float softplus = std::max(x, 0.0f) + std::log1p(std::exp(-std::abs(x)));
  return 2.0f * (kLog2 - u - softplus);
}

}  // namespace

TanhGaussian::TanhGaussian(int64_t act_dim, LogStdBounds bounds)
    : act_dim_(act_dim), bounds_(bounds) {
  if (act_dim <= 0) throw Error("nn: TanhGaussian act_dim must be positive");
  bounds.Validate();
}

TanhGaussianCache TanhGaussian::MakeCache(int64_t max_rows) const {
  TanhGaussianCache c;
  c.capacity = max_rows;
  c.mean.resize(max_rows, act_dim_);
  c.log_std.resize(max_rows, act_dim_);
  c.eps.resize(max_rows, act_dim_);
  c.action.resize(max_rows, act_dim_);
  c.log_prob.resize(max_rows, 1);
  return c;
}

void TanhGaussian::CheckRows(const char* what, ConstMatrixView out,
                             const TanhGaussianCache& cache) const {
  CheckShape(what, out, out.rows, 2 * act_dim_);
  if (out.rows > cache.capacity) {
    throw Error("nn: TanhGaussian rows " + std::to_string(out.rows) +
                " exceed the cache capacity " + std::to_string(cache.capacity));
  }
}

void TanhGaussian::Sample(ConstMatrixView out, std::span<Rng> streams,
                          TanhGaussianCache& cache) const {
  CheckRows("TanhGaussian out", out, cache);
  SampleStandardNormal(streams, TopRows(cache.eps, out.rows));
  Squash(out, out.rows, cache);
}

void TanhGaussian::Mode(ConstMatrixView out, TanhGaussianCache& cache) const {
  CheckRows("TanhGaussian out", out, cache);
  std::fill_n(cache.eps.data(), out.rows * act_dim_, 0.0f);
  Squash(out, out.rows, cache);
}

// mean, clamped log_std, action and log-prob from out and cache.eps.
void TanhGaussian::Squash(ConstMatrixView out, int64_t rows, TanhGaussianCache& cache) const {
  SplitMeanLogStd(out, bounds_, TopRows(cache.mean, rows), TopRows(cache.log_std, rows));
  const int64_t d = act_dim_;
  internal::ForRowBlocks(rows, 1, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* m = cache.mean.data() + r * d;
      const float* l = cache.log_std.data() + r * d;
      const float* e = cache.eps.data() + r * d;
      float* a = cache.action.data() + r * d;
      double log_prob = 0;
      for (int64_t j = 0; j < d; ++j) {
        const float u = m[j] + std::exp(l[j]) * e[j];
        a[j] = std::tanh(u);
        log_prob += -0.5f * e[j] * e[j] - l[j] - kHalfLog2Pi - LogOneMinusTanhSquared(u);
      }
      cache.log_prob(r, 0) = static_cast<float>(log_prob);
    }
  });
}

ConstMatrixView TanhGaussian::Action(const TanhGaussianCache& cache, int64_t rows) const {
  return TopRows(cache.action, rows);
}
ConstMatrixView TanhGaussian::LogProb(const TanhGaussianCache& cache, int64_t rows) const {
  return TopRows(cache.log_prob, rows);
}
ConstMatrixView TanhGaussian::Mean(const TanhGaussianCache& cache, int64_t rows) const {
  return TopRows(cache.mean, rows);
}
ConstMatrixView TanhGaussian::LogStd(const TanhGaussianCache& cache, int64_t rows) const {
  return TopRows(cache.log_std, rows);
}

void TanhGaussian::Backward(ConstMatrixView out, ConstMatrixView d_action,
                            ConstMatrixView d_log_prob, const TanhGaussianRegularizer& reg,
                            const TanhGaussianCache& cache, MatrixView d_out) const {
  CheckRows("TanhGaussian out", out, cache);
  const int64_t rows = out.rows, d = act_dim_;
  internal::CheckOptional("TanhGaussian d_action", d_action, rows, d);
  internal::CheckOptional("TanhGaussian d_log_prob", d_log_prob, rows, 1);
  CheckShape("TanhGaussian d_out", d_out, rows, 2 * d);
  const LogStdBounds b = bounds_;
  internal::ForRowBlocks(rows, 1, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* m = cache.mean.data() + r * d;
      const float* l = cache.log_std.data() + r * d;
      const float* e = cache.eps.data() + r * d;
      const float* a = cache.action.data() + r * d;
      const float* raw = out.Row(r) + d;
      const float dp = d_log_prob.data != nullptr ? d_log_prob.data[r] : 0.0f;
      float* g = d_out.Row(r);
      for (int64_t j = 0; j < d; ++j) {
        const float da = d_action.data != nullptr ? d_action.Row(r)[j] : 0.0f;
        // d log pi / du = 2 tanh(u) (from the correction); da/du = 1 - a^2
        const float du = 2.0f * a[j] * dp + da * (1.0f - a[j] * a[j]);
        // u = mean + exp(log_std) eps; log N(u) = -eps^2/2 - log_std - log(2 pi)/2 at fixed eps
        const float dl = -dp + du * std::exp(l[j]) * e[j] + 2.0f * reg.log_std_l2 * l[j];
        g[j] = du + 2.0f * reg.mean_l2 * m[j];
        g[d + j] = b.Contains(raw[j]) ? dl : 0.0f;
      }
    }
  });
}

}  // namespace apb::nn
