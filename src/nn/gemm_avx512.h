// An AVX-512 GEMM micro-kernel for the wide products of the networks (n >= 32 output
// columns): about 1.25x Eigen's own kernel on 256-wide layers (docs/benchmarks.md). Each output
// element is one chain of fused multiply-adds over k in increasing order, restarted at every
// kGemmTileK panel, so its value does not depend on how the rows or columns are tiled.
#pragma once

#include <cstdint>

#include "nn/gemm.h"

namespace apb::nn {

// Narrower outputs waste most of a 32-column register block: those stay on Eigen.
inline constexpr int64_t kPackedGemmMinCols = 32;

#if defined(__AVX512F__)
// C[m0:m1, n0:n1] = alpha * op(A) op(B) + beta * C over the whole k, with (n1 - n0) <=
// kGemmTileSerial.
void PackedGemmTile(Trans trans_a, Trans trans_b, int64_t m0, int64_t m1, int64_t n0,
                    int64_t n1, int64_t k, float alpha, const float* a, int64_t lda,
                    const float* b, int64_t ldb, float beta, float* c, int64_t ldc);
#endif

}  // namespace apb::nn
