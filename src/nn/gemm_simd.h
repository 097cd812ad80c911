// Building blocks of the SIMD GEMM kernels, written once for any vector traits V:
//   V::kLanes, V::kRegisters (vector registers), V::Reg, V::Mask; MakeMask(n) (the first n
//   lanes), Zero, Set1, Load, LoadMasked (zeros past the mask), Store, StoreMasked,
//   Broadcast(const float*), Fma(a, b, c) = a*b + c rounded once, Mul, Part8(x, h) (lanes
//   8h..8h+7 as __m256).
// gemm_avx512.cc and gemm_avx2.cc define V and instantiate the kernels. Every path computes an
// output element by the same operations in the same order, whatever the instruction set, so
// the two give the same bits; 8-lane helpers use AVX2 instructions on both.
// No masked load inside a k loop: GCC treats those builtins as reading any memory and then
// keeps the accumulators on the stack; ragged operands are copied into zero-padded buffers.
// Internal to src/nn: include only from those two files.
#pragma once

#include <immintrin.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <utility>

namespace apb::nn::gemm::simd {

// C's update at the end of a chain, the one formula every kernel uses:
//   first panel, beta == 0:  C = alpha * acc            (C's old contents never read)
//   first panel, beta != 1:  C = fma(alpha, acc, beta * C)
//   otherwise:               C = fma(alpha, acc, C)
struct Update {
  float alpha, beta;
  bool first;  // the first k panel: beta applies
};

// Which of the three cases applies, so that a kernel can choose once per block.
enum class UpdateKind { kOverwrite, kScaleOld, kAddOld };

inline UpdateKind KindOf(const Update& u) {
  if (u.first && u.beta == 0.0f) return UpdateKind::kOverwrite;
  return u.first && u.beta != 1.0f ? UpdateKind::kScaleOld : UpdateKind::kAddOld;
}

inline float UpdateScalar(float acc, const float* dst, const Update& u) {
  switch (KindOf(u)) {
    case UpdateKind::kOverwrite:
      return u.alpha * acc;
    case UpdateKind::kScaleOld:
      return std::fma(u.alpha, acc, u.beta * *dst);
    default:
      return std::fma(u.alpha, acc, *dst);
  }
}

// The same formula on a vector, its case known; `load` reads C's old values (only if needed).
template <class V, UpdateKind kKind, class LoadFn>
typename V::Reg UpdateVectorAs(typename V::Reg acc, LoadFn&& load, const Update& u) {
  const auto va = V::Set1(u.alpha);
  if constexpr (kKind == UpdateKind::kOverwrite) {
    return V::Mul(va, acc);
  } else {
    auto old = load();
    if constexpr (kKind == UpdateKind::kScaleOld) old = V::Mul(V::Set1(u.beta), old);
    return V::Fma(va, acc, old);
  }
}

template <class V, class LoadFn>
typename V::Reg UpdateVector(typename V::Reg acc, LoadFn&& load, const Update& u) {
  switch (KindOf(u)) {
    case UpdateKind::kOverwrite:
      return UpdateVectorAs<V, UpdateKind::kOverwrite>(acc, load, u);
    case UpdateKind::kScaleOld:
      return UpdateVectorAs<V, UpdateKind::kScaleOld>(acc, load, u);
    default:
      return UpdateVectorAs<V, UpdateKind::kAddOld>(acc, load, u);
  }
}

// AVX2 8-lane traits, used by both instruction sets for transposed stores.
struct Lanes8 {
  static constexpr int kLanes = 8;
  using Reg = __m256;
  static Reg Set1(float x) { return _mm256_set1_ps(x); }
  static Reg Mul(Reg a, Reg b) { return _mm256_mul_ps(a, b); }
  static Reg Fma(Reg a, Reg b, Reg c) { return _mm256_fmadd_ps(a, b, c); }
  static __m256i MakeMask(int n) {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
};

// In-place transpose of an 8 x 8 block held as 8 rows.
inline void Transpose8x8(__m256 (&r)[8]) {
  __m256 t[8], s[8];
  for (int i = 0; i < 4; ++i) {
    t[2 * i] = _mm256_unpacklo_ps(r[2 * i], r[2 * i + 1]);
    t[2 * i + 1] = _mm256_unpackhi_ps(r[2 * i], r[2 * i + 1]);
  }
  for (int i = 0; i < 2; ++i) {
    s[4 * i + 0] = _mm256_shuffle_ps(t[4 * i], t[4 * i + 2], 0x44);
    s[4 * i + 1] = _mm256_shuffle_ps(t[4 * i], t[4 * i + 2], 0xEE);
    s[4 * i + 2] = _mm256_shuffle_ps(t[4 * i + 1], t[4 * i + 3], 0x44);
    s[4 * i + 3] = _mm256_shuffle_ps(t[4 * i + 1], t[4 * i + 3], 0xEE);
  }
  for (int i = 0; i < 4; ++i) {
    r[i] = _mm256_permute2f128_ps(s[i], s[i + 4], 0x20);
    r[i + 4] = _mm256_permute2f128_ps(s[i], s[i + 4], 0x31);
  }
}

// 8 values (the first n valid) of C starting at dst, updated from acc.
inline void Update8(float* dst, __m256 acc, int n, const Update& u) {
  if (n >= 8) {
    _mm256_storeu_ps(dst, UpdateVector<Lanes8>(
                              acc, [&] { return _mm256_loadu_ps(dst); }, u));
  } else {
    const __m256i mask = Lanes8::MakeMask(n);
    _mm256_maskstore_ps(dst, mask,
                        UpdateVector<Lanes8>(
                            acc, [&] { return _mm256_maskload_ps(dst, mask); }, u));
  }
}

// ---- the chain micro-kernel ----

// One register block: out(r, q) = sum_p a(r, p) * b(p, q) for r < kRows, q < cols.
// `strips` register blocks side by side: out(r, q) = sum_p a(r, p) * b(p, q) for r < kRows
// and the block's columns (all of them but in the last block, `cols` there).
struct ChainBlock {
  // a (kRows x k), broadcast: kAByP ? a[p * a_step + r] : a[r * a_step + p]
  const float* a;
  int64_t a_step;
  const float* b;  // (k x cols), vectors: b[p * ldb + q], readable up to kVecs * kLanes
  int64_t ldb;
  int64_t b_step;  // from one block's b to the next
  int64_t k;
  // out(r, q) goes to c[r * ldc + q], or with transposed_c to c[q * ldc + r]
  float* c;
  int64_t ldc;
  int64_t c_step;  // from one block's c to the next
  int strips;
  int cols;
  Update update;
};

// A register block's sums into the rows of C, the update's case fixed (StoreChainBlock).
template <class V, int kRows, int kVecs, UpdateKind kKind>
[[gnu::always_inline]] inline void StoreRows(const typename V::Reg (&acc)[kRows][kVecs],
                                             float* c, int cols, int64_t ldc, const Update& u) {
  constexpr int L = V::kLanes;
#pragma GCC unroll 16
  for (int r = 0; r < kRows; ++r)
#pragma GCC unroll 16
    for (int v = 0; v < kVecs; ++v) {
      float* dst = c + r * ldc + v * L;
      if (cols >= (v + 1) * L) {
        V::Store(dst, UpdateVectorAs<V, kKind>(
                          acc[r][v], [&] { return V::Load(dst); }, u));
      } else if (cols > v * L) {
        const auto m = V::MakeMask(cols - v * L);
        V::StoreMasked(dst, m,
                       UpdateVectorAs<V, kKind>(
                           acc[r][v], [&] { return V::LoadMasked(dst, m); }, u));
      }
    }
}

// Writes a register block's sums to C (ChainKernel). Inlined, with constant loop bounds, so
// that acc stays in registers: passed by address, or indexed at run time, GCC would keep it on
// the stack and store it in every step of the k loop. ldc and u are the caller's locals: read
// through the block, GCC would load them again after every store to C, which might alias them.
template <class V, int kRows, int kVecs, bool kTransposedC>
[[gnu::always_inline]] inline void StoreChainBlock(const typename V::Reg (&acc)[kRows][kVecs],
                                                   float* c, int cols, int64_t ldc,
                                                   const Update& u) {
  static_assert(!kTransposedC || kRows <= 8, "a transposed store writes <= 8 values per row");
  constexpr int L = V::kLanes;
  // a single row of C^T with unit stride is a row of C too
  if (!kTransposedC || (kRows == 1 && ldc == 1)) {
    switch (KindOf(u)) {  // once per block, not per vector
      case UpdateKind::kOverwrite:
        return StoreRows<V, kRows, kVecs, UpdateKind::kOverwrite>(acc, c, cols, ldc, u);
      case UpdateKind::kScaleOld:
        return StoreRows<V, kRows, kVecs, UpdateKind::kScaleOld>(acc, c, cols, ldc, u);
      default:
        return StoreRows<V, kRows, kVecs, UpdateKind::kAddOld>(acc, c, cols, ldc, u);
    }
  } else if constexpr (kRows == 1) {  // a strided column of C
    alignas(64) float out[kVecs * L];
#pragma GCC unroll 16
    for (int v = 0; v < kVecs; ++v) V::Store(out + v * L, acc[0][v]);
    for (int q = 0; q < cols; ++q) {
      float* dst = c + q * ldc;
      *dst = UpdateScalar(out[q], dst, u);
    }
  } else if constexpr (kRows <= 8) {
#pragma GCC unroll 16
    for (int g = 0; g < kVecs * L / 8; ++g) {  // columns 8g..8g+7 of the block
      if (8 * g >= cols) break;
      __m256 t[8];
#pragma GCC unroll 8
      for (int r = 0; r < 8; ++r)
        t[r] = r < kRows ? V::Part8(acc[r][8 * g / L], (8 * g % L) / 8) : _mm256_setzero_ps();
      Transpose8x8(t);
      for (int q = 0; q < 8 && 8 * g + q < cols; ++q)
        Update8(c + (8 * g + q) * ldc, t[q], kRows, u);
    }
  }
}

template <class V, int kRows, int kVecs, bool kAByP, bool kTransposedC>
[[gnu::noinline]] void ChainKernel(const ChainBlock& x) {
  // Not inlined: inside the tile loops GCC runs out of registers and spills operands.
  using Reg = typename V::Reg;
  constexpr int L = V::kLanes;
  // x's fields in locals: GCC cannot tell that stores to acc or to C leave them unchanged
  const int64_t k = x.k, ldb = x.ldb, a_step = x.a_step, ldc = x.ldc;
  const int64_t b_step = x.b_step, c_step = x.c_step;
  const int strips = x.strips, last_cols = x.cols;
  const Update update = x.update;
  const float* a_row[kRows];  // kAByP: only a_row[0]
  for (int r = 0; r < kRows; ++r) a_row[r] = x.a + (kAByP ? r : r * a_step);
  const float* b0 = x.b;
  float* c = x.c;
  for (int s = 0; s < strips; ++s, b0 += b_step, c += c_step) {
    if (!kTransposedC && k >= 32) {  // C's lines arrive while the loop runs
      for (int r = 0; r < kRows; ++r)
        for (int v = 0; v < kVecs * L; v += 16)
          _mm_prefetch(reinterpret_cast<const char*>(c + r * ldc + v), _MM_HINT_T0);
    }
    Reg acc[kRows][kVecs];
    for (auto& row : acc)
      for (auto& v : row) v = V::Zero();
    const float* bp = b0;
    for (int64_t p = 0; p < k; ++p, bp += ldb) {
      Reg b[kVecs];
      for (int v = 0; v < kVecs; ++v) b[v] = V::Load(bp + v * L);
      for (int r = 0; r < kRows; ++r) {
        const Reg a = V::Broadcast(kAByP ? a_row[0] + p * a_step + r : a_row[r] + p);
        for (int v = 0; v < kVecs; ++v) acc[r][v] = V::Fma(a, b[v], acc[r][v]);
      }
    }
    StoreChainBlock<V, kRows, kVecs, kTransposedC>(acc, c, s + 1 < strips ? kVecs * L : last_cols,
                                                   ldc, update);
  }
}

using ChainFn = void (*)(const ChainBlock&);

// ChainKernel<rows = 1..N> for one choice of the other parameters.
template <class V, int kVecs, bool kAByP, bool kTransposedC, int... R>
constexpr auto RowsTable(std::integer_sequence<int, R...>) {
  return std::array<ChainFn, sizeof...(R)>{&ChainKernel<V, R + 1, kVecs, kAByP, kTransposedC>...};
}

}  // namespace apb::nn::gemm::simd
