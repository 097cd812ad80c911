#include "nn/transformer.h"

#include <algorithm>
#include <utility>

namespace apb::nn {

void TransformerConfig::Validate() const {
  if (dim <= 0) throw Error("nn: transformer dim must be positive, got " + std::to_string(dim));
  if (num_layers <= 0) {
    throw Error("nn: transformer num_layers must be positive, got " + std::to_string(num_layers));
  }
  if (mlp_dim <= 0) {
    throw Error("nn: transformer mlp_dim must be positive, got " + std::to_string(mlp_dim));
  }
  DropoutConfig{dropout, true}.Validate();
}

Transformer::Transformer(ParamSet& params, const std::string& name,
                         const TransformerConfig& config, int group)
    : config_((config.Validate(), config)),
      ln_f_(params, name + ".ln_f", config.dim, group) {
  blocks_.reserve(config.num_layers);
  for (int l = 0; l < config.num_layers; ++l) {
    blocks_.emplace_back(params, name + ".h." + std::to_string(l), config.dim, config.mlp_dim,
                         group);
  }
}

TransformerCache Transformer::MakeCache(int64_t max_rows, int64_t max_seq_len) const {
  TransformerCache c;
  c.capacity = max_rows;
  for (const auto& block : blocks_) c.blocks.push_back(block.MakeCache(max_rows, max_seq_len));
  c.scratch = blocks_.front().MakeScratch(max_rows);
  c.ln_f_stats = ln_f_.MakeCache(max_rows);
  c.out.resize(max_rows, config_.dim);
  c.d_a.resize(max_rows, config_.dim);
  c.d_b.resize(max_rows, config_.dim);
  return c;
}

void Transformer::InitGpt2(Rng& rng) {
  for (auto& block : blocks_) block.InitGpt2(config_.num_layers, rng);
  ln_f_.InitDefault();
}

void Transformer::Forward(const AttentionShape& shape, ConstMatrixView x,
                          std::span<const uint8_t> key_mask, bool training, uint64_t seed,
                          TransformerCache& cache) const {
  if (cache.blocks.size() != blocks_.size()) {
    throw Error("nn: Transformer cache made for " + std::to_string(cache.blocks.size()) +
                " blocks, the stack has " + std::to_string(blocks_.size()));
  }
  const DropoutConfig dropout{config_.dropout, training};
  ConstMatrixView in = x;
  for (size_t l = 0; l < blocks_.size(); ++l) {
    blocks_[l].Forward(shape, in, key_mask, dropout, DropoutSeed(seed, l, 0), cache.blocks[l]);
    in = blocks_[l].Output(cache.blocks[l]);
  }
  ln_f_.Forward(in, {cache.out.data(), shape.rows(), config_.dim}, cache.ln_f_stats);
}

ConstMatrixView Transformer::Output(const TransformerCache& cache) const {
  return {cache.out.data(), cache.blocks.front().shape.rows(), config_.dim};
}

void Transformer::Backward(ConstMatrixView x, ConstMatrixView d_out, TransformerCache& cache,
                           MatrixView d_x) {
  const int64_t n = cache.blocks.front().shape.rows(), c = config_.dim;
  CheckShape("Transformer d_out", d_out, n, c);
  CheckShape("Transformer d_x", d_x, n, c);
  MatrixView cur{cache.d_a.data(), n, c}, next{cache.d_b.data(), n, c};
  ln_f_.Backward(blocks_.back().Output(cache.blocks.back()), d_out, cache.ln_f_stats, cur);
  for (int l = static_cast<int>(blocks_.size()) - 1; l >= 0; --l) {
    ConstMatrixView in = l == 0 ? x : blocks_[l - 1].Output(cache.blocks[l - 1]);
    MatrixView dst = l == 0 ? d_x : next;
    blocks_[l].Backward(in, cur, cache.blocks[l], cache.scratch, dst);
    std::swap(cur, next);
  }
}

double Transformer::ForwardFlops(int64_t batch, int64_t seq_len) const {
  const double rows = double(batch) * seq_len, c = double(config_.dim);
  const double per_block = 2.0 * rows * (3 * c * c + c * c + 2 * c * config_.mlp_dim) +
                           2.0 * 2.0 * batch * double(seq_len) * seq_len * c;
  return per_block * config_.num_layers;
}

}  // namespace apb::nn
