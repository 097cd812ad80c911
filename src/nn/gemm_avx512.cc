// The AVX-512 instance of the SIMD GEMM kernels (gemm_simd.h): chain kernel 8 rows x 32 columns
// (16 accumulators: enough to hide the FMA latency on two FMA pipes, few enough to leave
// registers for the operands), dot kernel up to 8 rows x 3 columns (or 4 x 6).
#include "nn/gemm_isa.h"

#if defined(__AVX512F__)

#include <immintrin.h>

#include "nn/gemm_chain.h"
#include "nn/gemm_dot.h"

namespace apb::nn::gemm {
namespace {

struct Avx512 {
  static constexpr int kLanes = 16;
  static constexpr int kRegisters = 32;
  using Reg = __m512;
  using Mask = __mmask16;
  static Mask MakeMask(int n) {
    return n >= 16 ? Mask(0xFFFF) : n <= 0 ? Mask(0) : Mask((1u << n) - 1);
  }
  static Reg Zero() { return _mm512_setzero_ps(); }
  static Reg Set1(float x) { return _mm512_set1_ps(x); }
  static Reg Load(const float* p) { return _mm512_loadu_ps(p); }
  static Reg LoadMasked(const float* p, Mask m) { return _mm512_maskz_loadu_ps(m, p); }
  static void Store(float* p, Reg x) { _mm512_storeu_ps(p, x); }
  static void StoreMasked(float* p, Mask m, Reg x) { _mm512_mask_storeu_ps(p, m, x); }
  static Reg Broadcast(const float* p) { return _mm512_set1_ps(*p); }
  static Reg Fma(Reg a, Reg b, Reg c) { return _mm512_fmadd_ps(a, b, c); }
  static Reg Mul(Reg a, Reg b) { return _mm512_mul_ps(a, b); }
  static __m256 Part8(Reg x, int h) {
    return h == 0 ? _mm512_castps512_ps256(x)
                  : _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(x), 1));
  }
};

struct DotShape {
  static constexpr int kColsMax = 6;
  static constexpr int Rows(int cols) { return cols <= 3 ? 8 : cols == 4 ? 6 : 4; }
};

constexpr IsaKernels kKernels{"avx512 8x32", &simd::ChainTile<Avx512, 8, 2>,
                              &simd::ChainTileT<Avx512, 8>, &simd::DotTile<Avx512, DotShape>};

}  // namespace

const IsaKernels* Avx512Kernels() { return &kKernels; }

}  // namespace apb::nn::gemm

#else

namespace apb::nn::gemm {
const IsaKernels* Avx512Kernels() { return nullptr; }
}  // namespace apb::nn::gemm

#endif  // __AVX512F__
