// The AVX2+FMA instance of the SIMD GEMM kernels (gemm_simd.h): chain kernel 6 rows x 16
// columns (12 accumulators in 16 ymm registers, BLIS's Haswell/Zen blocking), dot kernel up to
// 4 rows x 1 column or 2 x 2 (each 16-lane partial sum takes two registers).
// Also built for AVX-512 CPUs, where the tests check it beside the AVX-512 kernels.
#include "nn/gemm_isa.h"

#if defined(__AVX2__) && defined(__FMA__)

#include <immintrin.h>

#include "nn/gemm_chain.h"
#include "nn/gemm_dot.h"

namespace apb::nn::gemm {
namespace {

struct Avx2 {
  static constexpr int kLanes = 8;
  static constexpr int kRegisters = 16;
  using Reg = __m256;
  using Mask = __m256i;
  static Mask MakeMask(int n) { return simd::Lanes8::MakeMask(n); }
  static Reg Zero() { return _mm256_setzero_ps(); }
  static Reg Set1(float x) { return _mm256_set1_ps(x); }
  static Reg Load(const float* p) { return _mm256_loadu_ps(p); }
  static Reg LoadMasked(const float* p, Mask m) { return _mm256_maskload_ps(p, m); }
  static void Store(float* p, Reg x) { _mm256_storeu_ps(p, x); }
  static void StoreMasked(float* p, Mask m, Reg x) { _mm256_maskstore_ps(p, m, x); }
  // not _mm256_broadcast_ss: GCC treats that builtin as reading any memory, acc included,
  // and stores the accumulators to the stack in every step
  static Reg Broadcast(const float* p) { return _mm256_set1_ps(*p); }
  static Reg Fma(Reg a, Reg b, Reg c) { return _mm256_fmadd_ps(a, b, c); }
  static Reg Mul(Reg a, Reg b) { return _mm256_mul_ps(a, b); }
  static __m256 Part8(Reg x, int) { return x; }
};

struct DotShape {
  static constexpr int kColsMax = 2;
  static constexpr int Rows(int cols) { return cols == 1 ? 4 : 2; }
};

constexpr IsaKernels kKernels{"avx2 6x16", &simd::ChainTile<Avx2, 6, 2>, &simd::ChainTileT<Avx2, 6>,
                              &simd::DotTile<Avx2, DotShape>};

}  // namespace

const IsaKernels* Avx2Kernels() { return &kKernels; }

}  // namespace apb::nn::gemm

#else

namespace apb::nn::gemm {
const IsaKernels* Avx2Kernels() { return nullptr; }
}  // namespace apb::nn::gemm

#endif  // __AVX2__ && __FMA__
