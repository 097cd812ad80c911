#include "nn/gemm.h"

#include "nn/gemm_avx512.h"

#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace apb::nn {
namespace {

using Stride = Eigen::OuterStride<>;
using ConstMap = Eigen::Map<const RowMatrix, Eigen::Unaligned, Stride>;
using Map = Eigen::Map<RowMatrix, Eigen::Unaligned, Stride>;

// Block (r0, c0, rows, cols) of op(X), where X is row-major with leading dimension ld.
template <class Fn>
void WithOpBlock(Trans t, const float* x, int64_t ld, int64_t r0, int64_t c0, int64_t rows,
                 int64_t cols, Fn&& fn) {
  if (t == Trans::kNo) {
    fn(ConstMap(x + r0 * ld + c0, rows, cols, Stride(ld)));
  } else {
    fn(ConstMap(x + c0 * ld + r0, cols, rows, Stride(ld)).transpose());
  }
}

// One output tile, summed over k tiles in increasing order.
void GemmTile(Trans trans_a, Trans trans_b, int64_t m0, int64_t m1, int64_t n0, int64_t n1,
              int64_t k, float alpha, const float* a, int64_t lda, const float* b,
              int64_t ldb, float beta, float* c, int64_t ldc) {
  Map c_tile(c + m0 * ldc + n0, m1 - m0, n1 - n0, Stride(ldc));
  if (beta == 0.0f) {
    c_tile.setZero();
  } else if (beta != 1.0f) {
    c_tile *= beta;
  }
  for (int64_t k0 = 0; k0 < k; k0 += kGemmTileK) {
    const int64_t kk = std::min(kGemmTileK, k - k0);
    WithOpBlock(trans_a, a, lda, m0, k0, m1 - m0, kk, [&](const auto& a_blk) {
      WithOpBlock(trans_b, b, ldb, k0, n0, kk, n1 - n0, [&](const auto& b_blk) {
        c_tile.noalias() += alpha * a_blk * b_blk;
      });
    });
  }
}

using TileFn = void (*)(Trans, Trans, int64_t, int64_t, int64_t, int64_t, int64_t, float,
                       const float*, int64_t, const float*, int64_t, float, float*, int64_t);

// Chosen from the whole product's width, so that every tile, and every row panel a caller
// computes on its own, runs the same kernel.
TileFn ChooseTile(int64_t n) {
#if defined(__AVX512F__)
  if (n >= kPackedGemmMinCols) return PackedGemmTile;
#endif
  (void)n;
  return GemmTile;
}

}  // namespace

void Gemm(Trans trans_a, Trans trans_b, int64_t m, int64_t n, int64_t k, float alpha,
          const float* a, int64_t lda, const float* b, int64_t ldb, float beta, float* c,
          int64_t ldc, Exec exec) {
  if (m <= 0 || n <= 0) return;
  if (m == 1 && n > 1) {
    // Eigen's GEMV heap-allocates for a single-row result; C^T = op(B)^T op(A)^T has one column
    auto flip = [](Trans t) { return t == Trans::kNo ? Trans::kYes : Trans::kNo; };
    return Gemm(flip(trans_b), flip(trans_a), n, 1, k, alpha, b, ldb, a, lda, beta, c, 1, exec);
  }
  const int64_t tile_m = exec == Exec::kSerial ? kGemmTileSerial : kGemmTileParallelM;
  const int64_t tile_n = kGemmTileSerial;
  const int64_t tiles_m = (m + tile_m - 1) / tile_m;
  const int64_t tiles_n = (n + tile_n - 1) / tile_n;
  const TileFn tile = ChooseTile(n);
  auto run = [&](int64_t tm, int64_t tn) {
    const int64_t m0 = tm * tile_m, n0 = tn * tile_n;
    tile(trans_a, trans_b, m0, std::min(m, m0 + tile_m), n0, std::min(n, n0 + tile_n), k, alpha,
         a, lda, b, ldb, beta, c, ldc);
  };
  if (exec == Exec::kSerial || tiles_m * tiles_n == 1) {
    for (int64_t tm = 0; tm < tiles_m; ++tm)
      for (int64_t tn = 0; tn < tiles_n; ++tn) run(tm, tn);
    return;
  }
  tbb::parallel_for(tbb::blocked_range2d<int64_t>(0, tiles_m, 1, 0, tiles_n, 1),
                    [&](const tbb::blocked_range2d<int64_t>& r) {
                      for (int64_t tm = r.rows().begin(); tm < r.rows().end(); ++tm)
                        for (int64_t tn = r.cols().begin(); tn < r.cols().end(); ++tn)
                          run(tm, tn);
                    });
}

}  // namespace apb::nn
