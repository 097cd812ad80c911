// Helpers shared by the src/nn tests: random buffers, a central-difference gradient checker,
// and the naive (triple-loop, double-accumulating) oracle of the affine layer.
#pragma once

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "common/rng.h"
#include "nn/tensor.h"

namespace apb::nn::testing {

inline RowMatrix RandomMatrix(int64_t rows, int64_t cols, Rng& rng, double scale = 1.0) {
  RowMatrix m(rows, cols);
  for (int64_t i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(scale * rng.Normal());
  return m;
}

inline void FillNormal(std::span<float> x, Rng& rng, double scale = 1.0) {
  for (float& v : x) v = static_cast<float>(scale * rng.Normal());
}

// sum(c .* y) in double: the scalar loss whose gradient w.r.t. y is c.
inline double Dot(ConstMatrixView y, const RowMatrix& c) {
  double s = 0;
  for (int64_t i = 0; i < y.rows * y.cols; ++i) s += double(y.data[i]) * c.data()[i];
  return s;
}

struct GradCheck {
  double eps = 1e-3;
  double atol = 2e-3;
  double rtol = 2e-2;
  int max_checks = 200;  // coordinates checked, evenly spread over x
};

// Checks analytic (x.size()) against central differences of loss() in x, perturbing x in place.
// A coordinate whose one-sided differences disagree has a ReLU kink within +-eps: it is skipped,
// and at most 3% of the checked coordinates may be skipped.
inline void ExpectGradient(std::span<float> x, std::span<const float> analytic,
                           const std::function<double()>& loss, const GradCheck& opt,
                           const char* what) {
  ASSERT_EQ(x.size(), analytic.size());
  const size_t stride = std::max<size_t>(1, x.size() / opt.max_checks);
  int failures = 0, checked = 0, skipped = 0;
  double max_abs = 0;
  const double center = loss();
  for (size_t i = 0; i < x.size(); i += stride) {
    const float saved = x[i];
    const float up = static_cast<float>(saved + opt.eps), down = static_cast<float>(saved - opt.eps);
    x[i] = up;
    const double plus = loss();
    x[i] = down;
    const double minus = loss();
    x[i] = saved;
    ++checked;
    const double fd = (plus - minus) / (double(up) - double(down));
    const double fwd = (plus - center) / (double(up) - saved);
    const double bwd = (center - minus) / (saved - double(down));
    const double an = analytic[i];
    auto tol = [&](double a, double b) {
      return opt.atol + opt.rtol * std::max(std::abs(a), std::abs(b));
    };
    if (std::abs(fwd - bwd) > tol(fwd, bwd)) {
      ++skipped;
      continue;
    }
    max_abs = std::max(max_abs, std::abs(an));
    if (std::abs(fd - an) > tol(fd, an)) {
      if (++failures <= 5) ADD_FAILURE() << what << "[" << i << "]: analytic " << an << " vs fd " << fd;
    }
  }
  EXPECT_EQ(failures, 0) << what;
  EXPECT_LE(skipped, std::max(1, checked * 3 / 100)) << what << ": too many kinks";
  EXPECT_GT(max_abs, 1e-4) << what << ": all checked gradients are ~0, the check is vacuous";
}

// y = x w^T + b (rows x out), naive.
inline RowMatrix NaiveAffine(const RowMatrix& x, const float* w, const float* b, int64_t out) {
  RowMatrix y(x.rows(), out);
  for (int64_t r = 0; r < x.rows(); ++r)
    for (int64_t o = 0; o < out; ++o) {
      double s = b[o];
      for (int64_t i = 0; i < x.cols(); ++i) s += double(x(r, i)) * w[o * x.cols() + i];
      y(r, o) = static_cast<float>(s);
    }
  return y;
}

// C = alpha * op(A) op(B) + beta * C (beta == 0: C's old contents ignored), naive, in double;
// row-major with leading dimensions, like nn::Gemm. t_a / t_b: whether A / B are transposed.
inline void NaiveGemm(bool t_a, bool t_b, int64_t m, int64_t n, int64_t k, float alpha,
                      const float* a, int64_t lda, const float* b, int64_t ldb, float beta,
                      float* c, int64_t ldc) {
  for (int64_t i = 0; i < m; ++i)
    for (int64_t j = 0; j < n; ++j) {
      double s = 0;
      for (int64_t p = 0; p < k; ++p)
        s += double(t_a ? a[p * lda + i] : a[i * lda + p]) * (t_b ? b[j * ldb + p] : b[p * ldb + j]);
      float& out = c[i * ldc + j];
      out = static_cast<float>(alpha * s + (beta == 0.0f ? 0.0 : double(beta) * out));
    }
}

inline void ExpectNear(ConstMatrixView a, ConstMatrixView b, double tol, const char* what) {
  ASSERT_EQ(a.rows, b.rows) << what;
  ASSERT_EQ(a.cols, b.cols) << what;
  for (int64_t i = 0; i < a.rows * a.cols; ++i) {
    ASSERT_NEAR(a.data[i], b.data[i], tol * (1.0 + std::abs(b.data[i]))) << what << " at " << i;
  }
}

inline bool BitEqual(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

// A key mask (batch * seq_len) of left-padded sequences: sequence b has its valid[b] real
// tokens at its end (1), padding before them (0).
inline std::vector<uint8_t> LeftPadMask(const std::vector<int>& valid, int64_t seq_len) {
  std::vector<uint8_t> mask;
  for (int v : valid)
    for (int64_t t = 0; t < seq_len; ++t) mask.push_back(t >= seq_len - v ? 1 : 0);
  return mask;
}

}  // namespace apb::nn::testing
