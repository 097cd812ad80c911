// The interface between nn::Gemm's tiling (gemm.cc) and the SIMD kernels of one instruction
// set (gemm_avx512.cc, gemm_avx2.cc, both built from the templates of gemm_simd.h). Internal
// to src/nn; tests reach the kernels through it to check each against the naive oracle.
#pragma once

#include <cstdint>

#include "nn/gemm.h"

namespace apb::nn::gemm {

// C (m x n) = alpha * op(A) * op(B) + beta * C, exactly Gemm's arguments.
struct Problem {
  Trans trans_a, trans_b;
  int64_t m, n, k;
  float alpha;
  const float* a;
  int64_t lda;
  const float* b;
  int64_t ldb;
  float beta;
  float* c;
  int64_t ldc;
};

// Products at least twice as large in m and n run in kTileLarge squares on the SIMD kernels:
// each packed panel of B serves more rows, each packed block of A more columns.
inline constexpr int64_t kTileLarge = 512;

// Computes the output tile C[m0:m1, n0:n1] over the whole k, with (n1 - n0) <= kTileLarge.
using TileFn = void (*)(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1);

// The kernels of one instruction set. Two summation orders (gemm_simd.h):
//  - chain: each element is one fused multiply-add chain over k in increasing order,
//    restarted at every kGemmTileK panel. `chain` keeps C's rows in the register block's rows,
//    `chain_t` holds C^T (for narrow outputs whose tall side then fills the vectors); both give
//    the same bits, as would any tiling.
//  - dot: each element is 16 interleaved partial sums over k (lane l takes p = l mod 16) added
//    by a fixed tree, for narrow products whose operands are both contiguous along k.
// The same code for every instruction set, so AVX2 and AVX-512 builds compute the same bits.
struct IsaKernels {
  const char* name;  // "avx512 8x32", shown by `apb --version`
  TileFn chain;      // any transposition
  TileFn chain_t;    // trans_a == kYes, trans_b == kNo only
  TileFn dot;        // trans_a == kNo, trans_b == kYes only
};

// The kernels this build carries (nullptr when the target CPU lacks the instruction set).
const IsaKernels* Avx512Kernels();
const IsaKernels* Avx2Kernels();

// The kernel of the Eigen fallback (builds without AVX2/FMA), also a TileFn.
void EigenTile(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1);

// The kernel Gemm runs for a product of this shape, and Gemm's tiling with a given kernel.
TileFn ChooseTile(Trans trans_a, Trans trans_b, int64_t n, int64_t k);
void RunTiles(TileFn tile, const Problem& p, Exec exec);

// Products narrower than this many output columns take the dot or chain_t kernel where their
// transpositions allow (gemm.cc). The same on every instruction set, so both compute the same
// bits; it depends on the product's shape only, never on m, so row panels match the whole.
inline constexpr int64_t kNarrowCols = 32;
// The dot kernel's fixed cost per element (its tree) pays off from this depth on.
inline constexpr int64_t kDotMinDepth = 64;

}  // namespace apb::nn::gemm
