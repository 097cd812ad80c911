// One pre-LN GPT-2 block (llm.c gpt2_forward's layer loop, HF GPT2Block), single-head:
//   x1 = x + drop(proj(attention(qkv(ln_1(x)))))
//   y  = x1 + drop(c_proj(relu(c_fc(ln_2(x1)))))
// with the key-padding causal attention of nn/attention.h, an MLP of width mlp_dim (4 x dim in
// GPT-2 and Meta-DT) and dropout after each branch (resid_pdrop) and on the attention weights
// (attn_pdrop). Parameter names follow GPT-2's: ln_1, attn.c_attn, attn.c_proj, ln_2, mlp.c_fc,
// mlp.c_proj. Rows are tokens, sequence b owning rows [b * seq_len, (b + 1) * seq_len).
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "common/rng.h"
#include "nn/attention.h"
#include "nn/dropout.h"
#include "nn/layer_norm.h"
#include "nn/params.h"
#include "nn/stacked_affine.h"
#include "nn/tensor.h"

namespace apb::nn {

// Caller-owned activations of one block's last Forward, sized for max_rows token rows.
struct BlockCache {
  int64_t capacity = 0;
  AttentionShape shape;       // of the last Forward
  DropoutConfig dropout;      // of the last Forward
  RowMatrix ln1, qkv, att;    // (capacity x dim), (capacity x 3 dim), (capacity x dim)
  LayerNormCache ln1_stats, ln2_stats;
  RowMatrix proj, keep1;      // (capacity x dim): dropped attention branch and its mask
  RowMatrix x1, ln2;          // (capacity x dim)
  RowMatrix h;                // (capacity x mlp_dim) after ReLU
  RowMatrix keep2;            // (capacity x dim) MLP branch dropout mask
  RowMatrix y;                // (capacity x dim) block output
  AttentionCache attention;
};

// Backward scratch, shareable by every block of a stack (used one block at a time).
struct BlockScratch {
  RowMatrix wide;   // (capacity x max(mlp_dim, 3 dim))
  RowMatrix d_b;    // (capacity x dim)
  RowMatrix d_c;    // (capacity x dim)
};

class TransformerBlock {
 public:
  // Registers the block's tensors as "<name>.ln_1.weight", ... in `group` of `params`.
  TransformerBlock(ParamSet& params, const std::string& name, int64_t dim, int64_t mlp_dim,
                   int group);

  BlockCache MakeCache(int64_t max_rows, int64_t max_seq_len) const;
  BlockScratch MakeScratch(int64_t max_rows) const;

  // GPT-2's initialisation: LayerNorms 1 / 0, weights ~ N(0, 0.02^2), the two c_proj weights
  // ~ N(0, (0.02 / sqrt(2 num_layers))^2), biases 0.
  void InitGpt2(int num_layers, Rng& rng);

  // Output(cache) = block(x (rows x dim)); key_mask (rows) as in AttentionForward. `seed` makes
  // the three dropout masks (DropoutSeed(seed, 0..2, 0)). x must stay unchanged until Backward.
  void Forward(const AttentionShape& shape, ConstMatrixView x, std::span<const uint8_t> key_mask,
               const DropoutConfig& dropout, uint64_t seed, BlockCache& cache) const;
  ConstMatrixView Output(const BlockCache& cache) const;

  // d_x (rows x dim) is OVERWRITTEN from d_y (rows x dim) (neither may alias the cache or the
  // scratch, nor each other); weight gradients ACCUMULATE.
  void Backward(ConstMatrixView x, ConstMatrixView d_y, BlockCache& cache, BlockScratch& scratch,
                MatrixView d_x);

  int64_t dim() const { return dim_; }
  int64_t mlp_dim() const { return mlp_dim_; }

 private:
  int64_t dim_, mlp_dim_;
  LayerNorm ln1_, ln2_;
  StackedAffine c_attn_, attn_proj_, c_fc_, mlp_proj_;
};

}  // namespace apb::nn
