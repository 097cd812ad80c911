// Row-major single-precision GEMM over SIMD kernels for the CPU the build targets (AVX-512 or
// AVX2+FMA, gemm_isa.h; Eigen's kernel on other CPUs), tiled so that the work splits into a
// fixed grid of output tiles. Every output element's value depends on the product's shape and
// operands only: not on the tiling, the thread count, or which rows a caller asks for (a row
// panel of C equals the same rows of the whole product). Nothing is heap-allocated.
#pragma once

#include <cstdint>

#include "nn/tensor.h"

namespace apb::nn {

enum class Trans { kNo, kYes };

// C (m x n) = alpha * op(A) * op(B) + beta * C, all row-major with leading dimensions
// lda, ldb, ldc. op(A) is (m x k): A is (m x lda) or, transposed, (k x lda). op(B) is (k x n).
// beta == 0 ignores C's old contents (NaNs included).
void Gemm(Trans trans_a, Trans trans_b, int64_t m, int64_t n, int64_t k, float alpha,
          const float* a, int64_t lda, const float* b, int64_t ldb, float beta, float* c,
          int64_t ldc, Exec exec);

// The kernel family this build runs, e.g. "avx512 8x32", "avx2 6x16" or "eigen" (for
// `apb --version` and run records: results differ in the last bits between families).
const char* GemmKernelName();

// Output tiles: kGemmTileSerial square for a serial call (one tile packs each operand once);
// kGemmTileParallelM rows x kGemmTileSerial columns for a parallel one (row panels, enough to
// spread); larger squares for large products (gemm_isa.h). The size follows the Exec mode and
// the shape, which a caller fixes from the problem, never from the thread count. k is summed in
// panels of kGemmTileK. Eigen's kernel (builds without AVX2) packs at most 256 x 256 floats
// (256 KiB), under the Eigen stack-allocation limit that CMakeLists.txt sets
// (EIGEN_STACK_ALLOCATION_LIMIT).
inline constexpr int64_t kGemmTileSerial = 256;
inline constexpr int64_t kGemmTileParallelM = 128;
inline constexpr int64_t kGemmTileK = 256;

}  // namespace apb::nn
