#include "nn/affine.h"

#include <algorithm>
#include <cmath>

#include "nn/gemm.h"

namespace apb::nn {

void AffineForward(int64_t rows, int64_t in_dim, int64_t out_dim, const float* x,
                   const float* w, const float* b, float* y, Exec exec) {
  Gemm(Trans::kNo, Trans::kYes, rows, out_dim, in_dim, 1.0f, x, in_dim, w, in_dim, 0.0f, y,
       out_dim, exec);
  Eigen::Map<RowMatrix> y_map(y, rows, out_dim);
  y_map.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(b, out_dim);
}

void AffineBackward(int64_t rows, int64_t in_dim, int64_t out_dim, const float* x,
                    const float* w, const float* d_y, float scale, float* d_x, float* d_w,
                    float* d_b, Exec exec) {
  if (d_x != nullptr) {
    Gemm(Trans::kNo, Trans::kNo, rows, in_dim, out_dim, 1.0f, d_y, out_dim, w, in_dim, 0.0f,
         d_x, in_dim, exec);
  }
  if (d_w != nullptr) {
    Gemm(Trans::kYes, Trans::kNo, out_dim, in_dim, rows, scale, d_y, out_dim, x, in_dim, 1.0f,
         d_w, in_dim, exec);
  }
  if (d_b != nullptr) {
    // Each column: its rows summed in order, then scaled and added in one rounding, whatever the vector
    // width or alignment (Eigen's colwise().sum() sums the columns it vectorises four rows at
    // a time and the others one by one, and which are which depends on both: the AVX2 and
    // AVX-512 builds would differ).
    constexpr int64_t kChunk = 64;
    for (int64_t j0 = 0; j0 < out_dim; j0 += kChunk) {
      const int64_t w = std::min(kChunk, out_dim - j0);
      float sum[kChunk] = {};
      for (int64_t r = 0; r < rows; ++r)
        for (int64_t j = 0; j < w; ++j) sum[j] += d_y[r * out_dim + j0 + j];
      for (int64_t j = 0; j < w; ++j) d_b[j0 + j] = std::fma(scale, sum[j], d_b[j0 + j]);
    }
  }
}

}  // namespace apb::nn
