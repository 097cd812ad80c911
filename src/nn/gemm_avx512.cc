#include "nn/gemm_avx512.h"

#if defined(__AVX512F__)

#include <immintrin.h>

#include <algorithm>

namespace apb::nn {
namespace {

// Register block: 8 rows x 32 columns, 16 accumulators (enough to hide the FMA latency on two
// FMA pipes, few enough to leave registers for the operands).
constexpr int kRows = 8;
constexpr int kVectors = 2;
constexpr int kCols = 16 * kVectors;

// c[0:rows, 0:cols] (leading dimension ldc) = alpha * sum_p ap[p][r] bp[p][c] + (first panel:
// beta * c, later panels: c). ap is kk x kRows, bp is kk x kCols, both zero-padded.
// Not inlined: inside the packing loops GCC runs out of registers and spills operands.
[[gnu::noinline]] void MicroKernel(int64_t kk, const float* ap, const float* bp, float* c,
                                   int64_t ldc, int rows, int cols, float alpha, float beta,
                                   bool first_panel) {
  __m512 acc[kRows][kVectors];
  for (auto& row : acc)
    for (auto& v : row) v = _mm512_setzero_ps();
  for (int64_t p = 0; p < kk; ++p) {
    __m512 b[kVectors];
    for (int v = 0; v < kVectors; ++v) b[v] = _mm512_load_ps(bp + p * kCols + 16 * v);
    for (int r = 0; r < kRows; ++r) {
      const __m512 a = _mm512_set1_ps(ap[p * kRows + r]);
      for (int v = 0; v < kVectors; ++v) acc[r][v] = _mm512_fmadd_ps(a, b[v], acc[r][v]);
    }
  }
  const __m512 va = _mm512_set1_ps(alpha), vb = _mm512_set1_ps(beta);
  for (int r = 0; r < rows; ++r)
    for (int v = 0; v < kVectors && 16 * v < cols; ++v) {
      const int left = cols - 16 * v;
      const __mmask16 mask = left >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << left) - 1);
      float* dst = c + r * ldc + 16 * v;
      __m512 out;
      if (first_panel && beta == 0.0f) {
        out = _mm512_mul_ps(va, acc[r][v]);  // C's old contents (NaNs included) never read
      } else {
        __m512 old = _mm512_maskz_loadu_ps(mask, dst);
        if (first_panel && beta != 1.0f) old = _mm512_mul_ps(vb, old);
        out = _mm512_fmadd_ps(va, acc[r][v], old);
      }
      _mm512_mask_storeu_ps(dst, mask, out);
    }
}

// op(B)[k0:k0+kk, n0:n1] as strips of kCols columns, each kk x kCols, padded with zeros.
void PackB(Trans trans_b, const float* b, int64_t ldb, int64_t k0, int64_t kk, int64_t n0,
           int64_t n1, float* out) {
  for (int64_t c0 = n0; c0 < n1; c0 += kCols, out += kk * kCols) {
    const int64_t width = std::min<int64_t>(kCols, n1 - c0);
    for (int64_t p = 0; p < kk; ++p) {
      float* dst = out + p * kCols;
      if (trans_b == Trans::kNo) {
        const float* src = b + (k0 + p) * ldb + c0;
        for (int64_t q = 0; q < width; ++q) dst[q] = src[q];
      } else {
        for (int64_t q = 0; q < width; ++q) dst[q] = b[(c0 + q) * ldb + k0 + p];
      }
      for (int64_t q = width; q < kCols; ++q) dst[q] = 0.0f;
    }
  }
}

// op(A)[i0:i0+rows, k0:k0+kk] as kk x kRows, padded with zero rows.
void PackA(Trans trans_a, const float* a, int64_t lda, int64_t i0, int rows, int64_t k0,
           int64_t kk, float* out) {
  for (int64_t p = 0; p < kk; ++p)
    for (int r = 0; r < kRows; ++r)
      out[p * kRows + r] = r >= rows                ? 0.0f
                           : trans_a == Trans::kNo ? a[(i0 + r) * lda + k0 + p]
                                                   : a[(k0 + p) * lda + i0 + r];
}

}  // namespace

void PackedGemmTile(Trans trans_a, Trans trans_b, int64_t m0, int64_t m1, int64_t n0,
                    int64_t n1, int64_t k, float alpha, const float* a, int64_t lda,
                    const float* b, int64_t ldb, float beta, float* c, int64_t ldc) {
  // on the stack like Eigen's own packing buffers: 256 KiB + 8 KiB
  alignas(64) float packed_b[kGemmTileK * kGemmTileSerial];
  alignas(64) float packed_a[kGemmTileK * kRows];
  if (k <= 0) {  // no products: C = beta * C
    for (int64_t i = m0; i < m1; ++i)
      for (int64_t j = n0; j < n1; ++j) c[i * ldc + j] = beta == 0.0f ? 0.0f : beta * c[i * ldc + j];
    return;
  }
  for (int64_t k0 = 0; k0 < k; k0 += kGemmTileK) {
    const int64_t kk = std::min(kGemmTileK, k - k0);
    PackB(trans_b, b, ldb, k0, kk, n0, n1, packed_b);
    for (int64_t i0 = m0; i0 < m1; i0 += kRows) {
      const int rows = static_cast<int>(std::min<int64_t>(kRows, m1 - i0));
      PackA(trans_a, a, lda, i0, rows, k0, kk, packed_a);
      const float* strip = packed_b;
      for (int64_t c0 = n0; c0 < n1; c0 += kCols, strip += kk * kCols)
        MicroKernel(kk, packed_a, strip, c + i0 * ldc + c0, ldc, rows,
                    static_cast<int>(std::min<int64_t>(kCols, n1 - c0)), alpha, beta, k0 == 0);
    }
  }
}

}  // namespace apb::nn

#endif  // __AVX512F__
