// A stack of pre-LN GPT-2 blocks with a final LayerNorm (GPT-2's h[0..L) and ln_f), on input
// embeddings rather than token ids: Meta-DT builds its own token embeddings and, as its
// trajectory GPT-2 does, adds no positional embedding. Dropout masks of block l come from
// DropoutSeed(seed, l, 0) (nn/dropout.h), so a (seed, step) pair fixes a training step.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"
#include "nn/transformer_block.h"

namespace apb::nn {

struct TransformerConfig {
  int64_t dim = 128;       // token width (Meta-DT: 128)
  int num_layers = 3;      // Meta-DT: 3
  int64_t mlp_dim = 512;   // 4 x dim
  float dropout = 0.1f;    // attention weights and both residual branches
  void Validate() const;   // apb::Error naming the field
};

// Caller-owned activations and scratch of one stack, sized for max_rows token rows.
struct TransformerCache {
  int64_t capacity = 0;
  std::vector<BlockCache> blocks;
  BlockScratch scratch;
  LayerNormCache ln_f_stats;
  RowMatrix out;   // (capacity x dim) after ln_f
  RowMatrix d_a;   // (capacity x dim) backward ping-pong
  RowMatrix d_b;   // (capacity x dim)
};

class Transformer {
 public:
  // Registers "<name>.h.<l>.*" and "<name>.ln_f.*" in `group` of `params`.
  Transformer(ParamSet& params, const std::string& name, const TransformerConfig& config,
              int group);

  TransformerCache MakeCache(int64_t max_rows, int64_t max_seq_len) const;
  void InitGpt2(Rng& rng);

  // Output(cache) (rows x dim) from x (rows x dim); `training` switches dropout on. x must stay
  // unchanged until Backward.
  void Forward(const AttentionShape& shape, ConstMatrixView x, std::span<const uint8_t> key_mask,
               bool training, uint64_t seed, TransformerCache& cache) const;
  ConstMatrixView Output(const TransformerCache& cache) const;
  // d_x (rows x dim) OVERWRITTEN from d_out (rows x dim); weight gradients ACCUMULATE.
  void Backward(ConstMatrixView x, ConstMatrixView d_out, TransformerCache& cache,
                MatrixView d_x);

  const TransformerConfig& config() const { return config_; }
  // GEMM flops of one forward over `batch` sequences of `seq_len` tokens.
  double ForwardFlops(int64_t batch, int64_t seq_len) const;

 private:
  TransformerConfig config_;
  std::vector<TransformerBlock> blocks_;
  LayerNorm ln_f_;
};

}  // namespace apb::nn
