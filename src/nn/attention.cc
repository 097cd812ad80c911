#include "nn/attention.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "nn/gemm.h"

namespace apb::nn {
namespace {

void CheckCall(const AttentionShape& s, ConstMatrixView qkv, const AttentionCache& cache) {
  if (s.batch <= 0 || s.seq_len <= 0 || s.dim <= 0) {
    throw Error("nn: attention needs positive batch, seq_len, dim");
  }
  if (s.rows() > cache.max_rows || s.seq_len > cache.max_seq_len) {
    throw Error("nn: attention of " + std::to_string(s.batch) + " sequences of " +
                std::to_string(s.seq_len) + " exceeds its cache (" +
                std::to_string(cache.max_rows) + " rows, seq_len " +
                std::to_string(cache.max_seq_len) + ")");
  }
  CheckShape("attention qkv", qkv, s.rows(), 3 * s.dim);
}

// Row t of one sequence's scores (seq_len), in place: softmax over the allowed keys, 0 elsewhere.
void MaskedSoftmaxRow(int64_t t, int64_t seq_len, const uint8_t* mask, float* row) {
  if (mask != nullptr && mask[t] == 0) {
    std::fill_n(row, seq_len, 0.0f);
    return;
  }
  auto allowed = [&](int64_t u) { return mask == nullptr || mask[u] != 0; };
  float max = -std::numeric_limits<float>::infinity();
  for (int64_t u = 0; u <= t; ++u)
    if (allowed(u)) max = std::max(max, row[u]);
  float sum = 0.0f;
  for (int64_t u = 0; u <= t; ++u) {
    row[u] = allowed(u) ? std::exp(row[u] - max) : 0.0f;
    sum += row[u];
  }
  const float inv = 1.0f / sum;  // sum >= 1: the row's maximum contributes exp(0)
  for (int64_t u = 0; u <= t; ++u) row[u] *= inv;
  std::fill(row + t + 1, row + seq_len, 0.0f);
}

}  // namespace

AttentionCache MakeAttentionCache(int64_t max_rows, int64_t max_seq_len) {
  AttentionCache c;
  c.max_rows = max_rows;
  c.max_seq_len = max_seq_len;
  const size_t n = static_cast<size_t>(max_rows * max_seq_len);
  c.probs.resize(n);
  c.keep.resize(n);
  c.dropped.resize(n);
  c.d_att.resize(n);
  return c;
}

void AttentionForward(const AttentionShape& s, ConstMatrixView qkv,
                      std::span<const uint8_t> key_mask, const DropoutConfig& dropout,
                      uint64_t seed, MatrixView out, AttentionCache& cache) {
  CheckCall(s, qkv, cache);
  CheckShape("attention out", out, s.rows(), s.dim);
  if (!key_mask.empty() && static_cast<int64_t>(key_mask.size()) != s.rows()) {
    throw Error("nn: attention key_mask has " + std::to_string(key_mask.size()) +
                " entries for " + std::to_string(s.rows()) + " rows");
  }
  const int64_t T = s.seq_len, C = s.dim, ld = 3 * C;
  const float scale = 1.0f / std::sqrt(static_cast<float>(C));
  float* probs = cache.probs.data();
  // scores and masked softmax, one sequence per task
  tbb::parallel_for(int64_t{0}, s.batch, [&](int64_t b) {
    const float* q = qkv.Row(b * T);
    float* p = probs + b * T * T;
    Gemm(Trans::kNo, Trans::kYes, T, T, C, scale, q, ld, q + C, ld, 0.0f, p, T, Exec::kSerial);
    const uint8_t* mask = key_mask.empty() ? nullptr : key_mask.data() + b * T;
    for (int64_t t = 0; t < T; ++t) MaskedSoftmaxRow(t, T, mask, p + t * T);
  });
  DropoutForward(dropout, seed, {probs, s.rows(), T}, {cache.dropped.data(), s.rows(), T},
                 {cache.keep.data(), s.rows(), T});
  tbb::parallel_for(int64_t{0}, s.batch, [&](int64_t b) {
    const float* v = qkv.Row(b * T) + 2 * C;
    Gemm(Trans::kNo, Trans::kNo, T, C, T, 1.0f, cache.dropped.data() + b * T * T, T, v, ld, 0.0f,
         out.Row(b * T), C, Exec::kSerial);
  });
}

void AttentionBackward(const AttentionShape& s, ConstMatrixView qkv,
                       const DropoutConfig& dropout, ConstMatrixView d_out,
                       AttentionCache& cache, MatrixView d_qkv) {
  CheckCall(s, qkv, cache);
  CheckShape("attention d_out", d_out, s.rows(), s.dim);
  CheckShape("attention d_qkv", d_qkv, s.rows(), 3 * s.dim);
  const int64_t T = s.seq_len, C = s.dim, ld = 3 * C;
  const float scale = 1.0f / std::sqrt(static_cast<float>(C));
  float* d_att = cache.d_att.data();
  // d_dropped = d_out v^T, d_v = dropped^T d_out
  tbb::parallel_for(int64_t{0}, s.batch, [&](int64_t b) {
    const float* v = qkv.Row(b * T) + 2 * C;
    const float* dy = d_out.Row(b * T);
    Gemm(Trans::kNo, Trans::kYes, T, T, C, 1.0f, dy, C, v, ld, 0.0f, d_att + b * T * T, T,
         Exec::kSerial);
    Gemm(Trans::kYes, Trans::kNo, T, C, T, 1.0f, cache.dropped.data() + b * T * T, T, dy, C,
         0.0f, d_qkv.Row(b * T) + 2 * C, ld, Exec::kSerial);
  });
  DropoutBackward(dropout, s.rows() * T, cache.keep.data(), d_att, d_att);
  // softmax backward: d_score = p * (d_p - sum(p * d_p)); then d_q = d_score k, d_k = d_score^T q
  tbb::parallel_for(int64_t{0}, s.batch, [&](int64_t b) {
    const float* p = cache.probs.data() + b * T * T;
    float* ds = d_att + b * T * T;
    for (int64_t t = 0; t < T; ++t) {
      const float* pr = p + t * T;
      float* dr = ds + t * T;
      float dot = 0.0f;
      for (int64_t u = 0; u <= t; ++u) dot += pr[u] * dr[u];
      for (int64_t u = 0; u <= t; ++u) dr[u] = pr[u] * (dr[u] - dot);
      std::fill(dr + t + 1, dr + T, 0.0f);
    }
    const float* q = qkv.Row(b * T);
    float* dq = d_qkv.Row(b * T);
    Gemm(Trans::kNo, Trans::kNo, T, C, T, scale, ds, T, q + C, ld, 0.0f, dq, ld, Exec::kSerial);
    Gemm(Trans::kYes, Trans::kNo, T, C, T, scale, ds, T, q, ld, 0.0f, dq + C, ld, Exec::kSerial);
  });
}

}  // namespace apb::nn
