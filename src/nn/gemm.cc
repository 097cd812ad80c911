#include "nn/gemm.h"

#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include "nn/gemm_isa.h"

namespace apb::nn {
namespace gemm {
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

// The SIMD kernels of the instruction set the build targets: AVX-512 over AVX2.
const IsaKernels* BuildKernels() {
  const IsaKernels* avx512 = Avx512Kernels();
  return avx512 != nullptr ? avx512 : Avx2Kernels();
}

}  // namespace

void EigenTile(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1) {
  Map c_tile(p.c + m0 * p.ldc + n0, m1 - m0, n1 - n0, Stride(p.ldc));
  if (p.beta == 0.0f) {
    c_tile.setZero();
  } else if (p.beta != 1.0f) {
    c_tile *= p.beta;
  }
  for (int64_t k0 = 0; k0 < p.k; k0 += kGemmTileK) {  // fixed order over k panels
    const int64_t kk = std::min(kGemmTileK, p.k - k0);
    WithOpBlock(p.trans_a, p.a, p.lda, m0, k0, m1 - m0, kk, [&](const auto& a_blk) {
      WithOpBlock(p.trans_b, p.b, p.ldb, k0, n0, kk, n1 - n0,
                  [&](const auto& b_blk) { c_tile.noalias() += p.alpha * a_blk * b_blk; });
    });
  }
}

TileFn ChooseTile(Trans trans_a, Trans trans_b, int64_t n, int64_t k) {
  const IsaKernels* isa = BuildKernels();
  if (isa == nullptr) return EigenTile;
  if (n < kNarrowCols && k >= kDotMinDepth && trans_a == Trans::kNo && trans_b == Trans::kYes)
    return isa->dot;
  if (n < kNarrowCols && trans_a == Trans::kYes && trans_b == Trans::kNo) return isa->chain_t;
  return isa->chain;
}

void RunTiles(TileFn tile, const Problem& p, Exec exec) {
  if (p.m <= 0 || p.n <= 0) return;
  if (p.k <= 0) {  // no products: C = beta * C
    for (int64_t i = 0; i < p.m; ++i)
      for (int64_t j = 0; j < p.n; ++j) {
        float& c = p.c[i * p.ldc + j];
        c = p.beta == 0.0f ? 0.0f : p.beta * c;
      }
    return;
  }
  int64_t tile_m = exec == Exec::kSerial ? kGemmTileSerial : kGemmTileParallelM;
  int64_t tile_n = kGemmTileSerial;
  if (tile != EigenTile && p.m >= 2 * kTileLarge && p.n >= 2 * kTileLarge) {
    tile_m = tile_n = kTileLarge;  // the SIMD kernels' bits do not depend on the tiling
  }
  const int64_t tiles_m = (p.m + tile_m - 1) / tile_m;
  const int64_t tiles_n = (p.n + tile_n - 1) / tile_n;
  auto run = [&](int64_t tm, int64_t tn) {
    const int64_t m0 = tm * tile_m, n0 = tn * tile_n;
    tile(p, m0, std::min(p.m, m0 + tile_m), n0, std::min(p.n, n0 + tile_n));
  };
  if (exec == Exec::kSerial || tiles_m * tiles_n == 1) {
    for (int64_t tm = 0; tm < tiles_m; ++tm)
      for (int64_t tn = 0; tn < tiles_n; ++tn) run(tm, tn);
    return;
  }
  tbb::parallel_for(tbb::blocked_range2d<int64_t>(0, tiles_m, 1, 0, tiles_n, 1),
                    [&](const tbb::blocked_range2d<int64_t>& r) {
                      for (int64_t tm = r.rows().begin(); tm < r.rows().end(); ++tm)
                        for (int64_t tn = r.cols().begin(); tn < r.cols().end(); ++tn) run(tm, tn);
                    });
}

}  // namespace gemm

void Gemm(Trans trans_a, Trans trans_b, int64_t m, int64_t n, int64_t k, float alpha,
          const float* a, int64_t lda, const float* b, int64_t ldb, float beta, float* c,
          int64_t ldc, Exec exec) {
  if (m == 1 && n > 1) {
    // one row of C: C^T = op(B)^T op(A)^T has one column (Eigen's GEMV heap-allocates for a
    // single-row result; the SIMD kernels are faster with the long side in their vectors)
    auto flip = [](Trans t) { return t == Trans::kNo ? Trans::kYes : Trans::kNo; };
    return Gemm(flip(trans_b), flip(trans_a), n, 1, k, alpha, b, ldb, a, lda, beta, c, 1, exec);
  }
  const gemm::Problem p{trans_a, trans_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc};
  gemm::RunTiles(gemm::ChooseTile(trans_a, trans_b, n, k), p, exec);
}

const char* GemmKernelName() {
  const gemm::IsaKernels* isa = gemm::BuildKernels();
  return isa != nullptr ? isa->name : "eigen";
}

}  // namespace apb::nn
