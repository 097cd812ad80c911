// Single-head causal self-attention over a batch of sequences with a key padding mask: the core
// of GPT-2's attention (llm.c attention_forward/backward), between the qkv and output
// projections that the transformer block owns. Sequence b holds rows [b * seq_len,
// (b + 1) * seq_len) of every buffer. Query t of sequence b attends to keys u <= t whose
// key_mask[b * seq_len + u] is 1; Meta-DT left-pads short segments, and padded keys are never
// attended. A padded query row (mask 0) attends to nothing: its output and its gradient are 0.
// Dropout acts on the attention weights (GPT-2's attn_pdrop). Every product is an nn::Gemm per
// sequence; sequences run in parallel, each on one thread, so results do not depend on the
// thread count.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "nn/dropout.h"
#include "nn/tensor.h"

namespace apb::nn {

// Caller-owned workspace, sized for at most max_rows = batch * seq_len rows and seq_len <=
// max_seq_len; buffers are used as (rows x seq_len) with the actual seq_len.
struct AttentionCache {
  int64_t max_rows = 0;
  int64_t max_seq_len = 0;
  std::vector<float> probs;    // (rows x seq_len) softmax weights, 0 where masked
  std::vector<float> keep;     // (rows x seq_len) dropout scales
  std::vector<float> dropped;  // (rows x seq_len) weights after dropout
  std::vector<float> d_att;    // (rows x seq_len) backward scratch
};

AttentionCache MakeAttentionCache(int64_t max_rows, int64_t max_seq_len);

// Shapes of one call; dim is the width of q, k, v and of the output.
struct AttentionShape {
  int64_t batch = 0;
  int64_t seq_len = 0;
  int64_t dim = 0;
  int64_t rows() const { return batch * seq_len; }
};

// out (rows x dim) = softmax(q k^T / sqrt(dim), masked) v, with q, k, v the column blocks
// [0, dim), [dim, 2 dim), [2 dim, 3 dim) of qkv (rows x 3 dim). key_mask (rows) of 0/1, or empty
// for all keys valid. Dropout on the weights uses DropoutForward(dropout, seed, ...) over the
// (rows x seq_len) weight matrix.
void AttentionForward(const AttentionShape& shape, ConstMatrixView qkv,
                      std::span<const uint8_t> key_mask, const DropoutConfig& dropout,
                      uint64_t seed, MatrixView out, AttentionCache& cache);

// d_qkv (rows x 3 dim) is OVERWRITTEN from d_out (rows x dim), given the last Forward's qkv and
// cache.
void AttentionBackward(const AttentionShape& shape, ConstMatrixView qkv,
                       const DropoutConfig& dropout, ConstMatrixView d_out,
                       AttentionCache& cache, MatrixView d_qkv);

}  // namespace apb::nn
