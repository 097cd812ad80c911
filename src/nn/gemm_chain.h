// Tile drivers of the chain kernel (gemm_simd.h) for one instruction set's traits V:
//  - ChainTile: C's rows in the register block's rows (broadcast from op(A)), op(B)'s columns
//    in its vectors; op(B) packed into zero-padded strips unless read directly is as good.
//  - ChainTileT: C^T = op(B)^T op(A)^T for weight gradients with few output columns (A^T B,
//    n < kNarrowCols): those columns are broadcast, the long m side fills the vectors, and
//    both operands are read in place.
// Both sum each element over k in the same order, so they give the same bits.
// Internal to src/nn: include only from gemm_avx512.cc and gemm_avx2.cc.
#pragma once

#include <algorithm>
#include <cstdint>

#include "nn/gemm_isa.h"
#include "nn/gemm_simd.h"

namespace apb::nn::gemm::simd {

// dst (kk x width, row stride width) = src^T, src being (w x kk) with leading dimension ld;
// columns w..width of dst are zero.
inline void PackTransposed(const float* src, int64_t ld, int64_t w, int64_t kk, int width,
                           float* dst) {
  int64_t j0 = 0;
  for (; j0 + 8 <= w; j0 += 8) {
    int64_t q = 0;
    for (; q + 8 <= kk; q += 8) {
      __m256 r[8];
      for (int i = 0; i < 8; ++i) r[i] = _mm256_loadu_ps(src + (j0 + i) * ld + q);
      Transpose8x8(r);
      for (int i = 0; i < 8; ++i) _mm256_storeu_ps(dst + (q + i) * width + j0, r[i]);
    }
    for (; q < kk; ++q)
      for (int i = 0; i < 8; ++i) dst[q * width + j0 + i] = src[(j0 + i) * ld + q];
  }
  for (; j0 < w; ++j0)
    for (int64_t q = 0; q < kk; ++q) dst[q * width + j0] = src[j0 * ld + q];
  for (int64_t q = 0; q < kk; ++q)
    for (int64_t j = w; j < width; ++j) dst[q * width + j] = 0.0f;
}

// dst (rows x width) = src (rows x cols, leading dimension ld) padded with zero columns;
// width is a multiple of V::kLanes. Masked loads only for the ragged vector: AVX2's
// vmaskmovps is slow on AMD's cores (on a Zen 1-class EPYC these copies took half the packing
// time of a TD3 update with every lane set).
template <class V>
void CopyPadded(const float* src, int64_t ld, int64_t rows, int cols, int width, float* dst) {
  const int full = std::min(cols, width) / V::kLanes * V::kLanes;
  for (int64_t q = 0; q < rows; ++q) {
    int v = 0;
    for (; v < full; v += V::kLanes) V::Store(dst + q * width + v, V::Load(src + q * ld + v));
    for (; v < width; v += V::kLanes)
      V::Store(dst + q * width + v, V::LoadMasked(src + q * ld + v, V::MakeMask(cols - v)));
  }
}

// op(A)[i0:i0+rows, k0:k0+kk] as (kk x width): rows <= width values per k, contiguous; width
// a multiple of 8.
inline void PackA(const Problem& p, int64_t i0, int rows, int64_t k0, int64_t kk, int width,
                  float* out) {
  for (int g = 0; g < width; g += 8) {  // groups of 8 rows
    const int n = std::min(8, std::max(0, rows - g));
    if (p.trans_a == Trans::kYes) {  // already contiguous per k, at stride lda
      const float* a = p.a + k0 * p.lda + i0 + g;
      // No mask where 8 values are in op(A) (see CopyPadded): the kernel broadcasts only the
      // block's first `rows` values per k, so what the other lanes hold is never read.
      if (i0 + g + 8 <= p.m) {
        for (int64_t q = 0; q < kk; ++q)
          _mm256_storeu_ps(out + q * width + g, _mm256_loadu_ps(a + q * p.lda));
      } else {
        const __m256i mask = Lanes8::MakeMask(n);
        for (int64_t q = 0; q < kk; ++q)
          _mm256_storeu_ps(out + q * width + g, _mm256_maskload_ps(a + q * p.lda, mask));
      }
      continue;
    }
    const float* a = p.a + (i0 + g) * p.lda + k0;
    int64_t q0 = 0;
    for (; q0 + 8 <= kk; q0 += 8) {
      __m256 r[8];
      for (int i = 0; i < 8; ++i)
        r[i] = i < n ? _mm256_loadu_ps(a + i * p.lda + q0) : _mm256_setzero_ps();
      Transpose8x8(r);
      for (int i = 0; i < 8; ++i) _mm256_storeu_ps(out + (q0 + i) * width + g, r[i]);
    }
    for (; q0 < kk; ++q0)
      for (int i = 0; i < 8; ++i) out[q0 * width + g + i] = i < n ? a[i * p.lda + q0] : 0.0f;
  }
}

// op(B)[k0:k0+kk, n0:n1] as strips of `width` columns, each (kk x width), zero-padded.
template <class V>
void PackB(const Problem& p, int64_t k0, int64_t kk, int64_t n0, int64_t n1, int width,
           float* out) {
  for (int64_t c0 = n0; c0 < n1; c0 += width, out += kk * width) {
    const int w = static_cast<int>(std::min<int64_t>(width, n1 - c0));
    if (p.trans_b == Trans::kYes) {
      PackTransposed(p.b + c0 * p.ldb + k0, p.ldb, w, kk, width, out);
    } else {
      CopyPadded<V>(p.b + k0 * p.ldb + c0, p.ldb, kk, w, width, out);
    }
  }
}

template <class V, int kRows, int kVecs>
void ChainTile(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1) {
  constexpr int kCols = kVecs * V::kLanes;
  using Seq = std::make_integer_sequence<int, kRows>;
  static constexpr std::array<ChainFn, kRows> kTables[2] = {
      // [A transposed][rows - 1]
      RowsTable<V, kVecs, false, false>(Seq()), RowsTable<V, kVecs, true, false>(Seq())};
  // On the stack like Eigen's own packing buffers: 512 KiB.
  alignas(64) float packed[kGemmTileK * kTileLarge];
  constexpr int kPackedA = (kRows + 7) / 8 * 8;  // values per k of a packed row block
  alignas(64) float packed_a[kGemmTileK * kPackedA];
  // A single row block uses each element of B once: packing would cost more than it saves,
  // unless the columns are ragged.
  const bool pack = p.trans_b == Trans::kYes || m1 - m0 > kRows || (n1 - n0) % kCols != 0;
  const bool a_by_p = p.trans_a == Trans::kYes;
  for (int64_t k0 = 0; k0 < p.k; k0 += kGemmTileK) {
    const int64_t kk = std::min(kGemmTileK, p.k - k0);
    if (pack) PackB<V>(p, k0, kk, n0, n1, kCols, packed);
    for (int64_t i0 = m0; i0 < m1; i0 += kRows) {
      const int rows = static_cast<int>(std::min<int64_t>(kRows, m1 - i0));
      ChainBlock x;
      x.a = a_by_p ? p.a + k0 * p.lda + i0 : p.a + i0 * p.lda + k0;
      x.a_step = p.lda;
      bool a_packed = a_by_p;
      if (n1 - n0 > kCols) {  // reused by several strips: contiguous is faster
        PackA(p, i0, rows, k0, kk, kPackedA, packed_a);
        x.a = packed_a;
        x.a_step = kPackedA;
        a_packed = true;
      }
      x.b = pack ? packed : p.b + k0 * p.ldb + n0;
      x.ldb = pack ? kCols : p.ldb;
      x.b_step = pack ? kk * kCols : kCols;
      x.k = kk;
      x.c = p.c + i0 * p.ldc + n0;
      x.ldc = p.ldc;
      x.c_step = kCols;
      x.strips = static_cast<int>((n1 - n0 + kCols - 1) / kCols);
      x.cols = static_cast<int>(n1 - n0 - (x.strips - 1) * kCols);
      x.update = {p.alpha, p.beta, k0 == 0};
      kTables[a_packed][rows - 1](x);
    }
  }
}

// Vectors per row of ChainTileT's register block: up to 8, as many as the registers hold
// beside one vector of B each and a broadcast (few rows need long rows to keep 8 FMA chains).
template <class V>
constexpr int TransposedVecs(int rows) {
  int vecs = rows >= 4 ? 2 : 8;
  while (vecs > 2 && (rows + 1) * vecs + 1 > V::kRegisters) --vecs;
  return vecs;
}

template <class V, int... R>
constexpr auto TransposedTable(std::integer_sequence<int, R...>) {
  return std::array<ChainFn, sizeof...(R)>{
      &ChainKernel<V, R + 1, TransposedVecs<V>(R + 1), true, true>...};
}

// Requires trans_a == kYes and trans_b == kNo: both operands are then contiguous along C^T's
// rows. At most kRows output columns per block, in blocks of equal size.
template <class V, int kRows>
void ChainTileT(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1) {
  static constexpr std::array<ChainFn, kRows> kTable =
      TransposedTable<V>(std::make_integer_sequence<int, kRows>());
  constexpr int kWidest = TransposedVecs<V>(1) * V::kLanes;
  alignas(64) float ragged[kGemmTileK * kWidest];  // a last, narrower block of rows of C
  int64_t ragged_at = -1, ragged_width = 0;        // what `ragged` holds
  const int64_t blocks = (n1 - n0 + kRows - 1) / kRows;
  const int64_t size = (n1 - n0 + blocks - 1) / blocks;
  for (int64_t k0 = 0; k0 < p.k; k0 += kGemmTileK, ragged_at = -1) {
    const int64_t kk = std::min(kGemmTileK, p.k - k0);
    for (int64_t j0 = n0; j0 < n1; j0 += size) {
      const int rows = static_cast<int>(std::min(size, n1 - j0));
      const int width = TransposedVecs<V>(rows) * V::kLanes;
      ChainBlock x;
      x.a = p.b + k0 * p.ldb + j0;  // C^T's row r = op(B)'s column j0 + r
      x.a_step = p.ldb;
      x.k = kk;
      x.ldc = p.ldc;
      x.update = {p.alpha, p.beta, k0 == 0};
      const int64_t full = (m1 - m0) / width;  // blocks of op(A)^T read in place
      if (full > 0) {
        x.b = p.a + k0 * p.lda + m0;
        x.ldb = p.lda;
        x.b_step = width;
        x.c = p.c + m0 * p.ldc + j0;
        x.c_step = width * p.ldc;
        x.strips = static_cast<int>(full);
        x.cols = width;
        kTable[rows - 1](x);
      }
      const int64_t i0 = m0 + full * width;
      if (i0 < m1) {  // the ragged end, zero-padded to the block's width
        x.cols = static_cast<int>(m1 - i0);
        if (ragged_at != i0 || ragged_width != width) {
          CopyPadded<V>(p.a + k0 * p.lda + i0, p.lda, kk, x.cols, width, ragged);
          ragged_at = i0;
          ragged_width = width;
        }
        x.b = ragged;
        x.ldb = width;
        x.b_step = 0;
        x.c = p.c + i0 * p.ldc + j0;
        x.c_step = 0;
        x.strips = 1;
        kTable[rows - 1](x);
      }
    }
  }
}

}  // namespace apb::nn::gemm::simd
