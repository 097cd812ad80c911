// The dot kernel for narrow forward products X W^T (trans_a == kNo, trans_b == kYes, n <
// kNarrowCols: the action layer, Q heads, adapters), where both operands are contiguous along
// k: each output element is 16 partial sums over k (lane l takes p = l, l + 16, ...; the tail
// is zero-padded), added by a fixed tree (lanes l + l+8, then +4, +2, +1). The 16
// lanes are one AVX-512 register or two AVX2 ones, with the same operations, so both
// instruction sets give the same bits. Internal to src/nn, like gemm_simd.h.
#pragma once

#include <algorithm>
#include <cstdint>

#include "nn/gemm_isa.h"
#include "nn/gemm_simd.h"

namespace apb::nn::gemm::simd {

template <class V>
struct Vec16 {
  static constexpr int kParts = 16 / V::kLanes;
  typename V::Reg part[kParts];
};

template <class V>
Vec16<V> Load16(const float* p) {
  Vec16<V> v;
  for (int i = 0; i < Vec16<V>::kParts; ++i) v.part[i] = V::Load(p + i * V::kLanes);
  return v;
}

template <class V>
void Fma16(const Vec16<V>& a, const Vec16<V>& b, Vec16<V>& acc) {
  for (int i = 0; i < Vec16<V>::kParts; ++i)
    acc.part[i] = V::Fma(a.part[i], b.part[i], acc.part[i]);
}

// Lanes 8g..8g+7 of v.
template <class V>
__m256 Group8(const Vec16<V>& v, int g) {
  return V::Part8(v.part[g * 8 / V::kLanes], (g * 8 % V::kLanes) / 8);
}

template <class V>
float Sum16(const Vec16<V>& v) {
  const __m256 s8 = _mm256_add_ps(Group8(v, 0), Group8(v, 1));
  const __m128 s4 = _mm_add_ps(_mm256_castps256_ps128(s8), _mm256_extractf128_ps(s8, 1));
  const __m128 s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
  return _mm_cvtss_f32(_mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1)));
}

// out(r, s) = dot(a row r, b row s) for r < rows, s < cols; rows past `rows` and columns past
// `cols` recompute row / column 0 (always readable) and are not stored.
struct DotBlock {
  const float* a;  // (rows x k), leading dimension lda
  int64_t lda;
  const float* b;  // (cols x k), leading dimension ldb
  int64_t ldb;
  int64_t k;
  float* c;  // (rows x cols), leading dimension ldc
  int64_t ldc;
  int rows, cols;
  Update update;
};

template <class V, int kRows, int kCols>
[[gnu::noinline]] void DotKernel(const DotBlock& x) {
  Vec16<V> acc[kRows][kCols];
  for (auto& row : acc)
    for (auto& v : row)
      for (auto& part : v.part) part = V::Zero();
  const float* a[kRows];
  const float* b[kCols];
  for (int r = 0; r < kRows; ++r) a[r] = x.a + (r < x.rows ? r : 0) * x.lda;
  for (int s = 0; s < kCols; ++s) b[s] = x.b + (s < x.cols ? s : 0) * x.ldb;
  // 16 products per element from a_at[r] + p and b_at[s] + p; the operand with fewer rows is
  // held in registers, the other streamed
  auto step = [&](const float* const(&a_at)[kRows], const float* const(&b_at)[kCols], int64_t p) {
    if constexpr (kCols <= kRows) {
      Vec16<V> bv[kCols];
      for (int s = 0; s < kCols; ++s) bv[s] = Load16<V>(b_at[s] + p);
      for (int r = 0; r < kRows; ++r) {
        const Vec16<V> av = Load16<V>(a_at[r] + p);
        for (int s = 0; s < kCols; ++s) Fma16(av, bv[s], acc[r][s]);
      }
    } else {
      Vec16<V> av[kRows];
      for (int r = 0; r < kRows; ++r) av[r] = Load16<V>(a_at[r] + p);
      for (int s = 0; s < kCols; ++s) {
        const Vec16<V> bv = Load16<V>(b_at[s] + p);
        for (int r = 0; r < kRows; ++r) Fma16(av[r], bv, acc[r][s]);
      }
    }
  };
  const int64_t k = x.k, full = k / 16 * 16;
  for (int64_t p = 0; p < full; p += 16) step(a, b, p);
  if (full < k) {  // the ragged end of k, zero-padded (a masked load would spill acc)
    alignas(64) float tail[kRows + kCols][16] = {};
    const float* a_tail[kRows];
    const float* b_tail[kCols];
    for (int r = 0; r < kRows; ++r) {
      for (int64_t p = full; p < k; ++p) tail[r][p - full] = a[r][p];
      a_tail[r] = tail[r];
    }
    for (int s = 0; s < kCols; ++s) {
      for (int64_t p = full; p < k; ++p) tail[kRows + s][p - full] = b[s][p];
      b_tail[s] = tail[kRows + s];
    }
    step(a_tail, b_tail, 0);
  }
  // constant bounds: acc stays in registers; x's fields in locals, as stores to C could
  // change them for all GCC knows (gemm_simd.h)
  const int rows = x.rows, cols = x.cols;
  const int64_t ldc = x.ldc;
  const Update update = x.update;
  float* c = x.c;
#pragma GCC unroll 16
  for (int r = 0; r < kRows; ++r)
#pragma GCC unroll 16
    for (int s = 0; s < kCols; ++s) {
      if (r >= rows || s >= cols) continue;
      float* dst = c + r * ldc + s;
      *dst = UpdateScalar(Sum16(acc[r][s]), dst, update);
    }
}

using DotFn = void (*)(const DotBlock&);

template <class V, class Shape, int... S>
constexpr auto DotTable(std::integer_sequence<int, S...>) {
  return std::array<DotFn, sizeof...(S)>{&DotKernel<V, Shape::Rows(S + 1), S + 1>...};
}

// Shape::kColsMax columns of C per register block at most, Shape::Rows(cols) rows.
template <class V, class Shape>
void DotTile(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1) {
  static constexpr auto kTable =
      DotTable<V, Shape>(std::make_integer_sequence<int, Shape::kColsMax>());
  const int64_t blocks = (n1 - n0 + Shape::kColsMax - 1) / Shape::kColsMax;
  const int64_t size = (n1 - n0 + blocks - 1) / blocks;
  DotBlock x;
  x.lda = p.lda;
  x.ldb = p.ldb;
  x.k = p.k;
  x.ldc = p.ldc;
  x.update = {p.alpha, p.beta, true};
  for (int64_t j0 = n0; j0 < n1; j0 += size) {
    x.cols = static_cast<int>(std::min(size, n1 - j0));
    const int rows = Shape::Rows(x.cols);
    for (int64_t i0 = m0; i0 < m1; i0 += rows) {
      x.rows = static_cast<int>(std::min<int64_t>(rows, m1 - i0));
      x.a = p.a + i0 * p.lda;
      x.b = p.b + j0 * p.ldb;
      x.c = p.c + i0 * p.ldc + j0;
      kTable[x.cols - 1](x);
    }
  }
}

}  // namespace apb::nn::gemm::simd
