#include "nn/transformer_block.h"

#include <algorithm>
#include <cmath>

#include "nn/activation.h"

namespace apb::nn {
namespace {

// dst (rows x cols) += src, in place.
void AddInPlace(ConstMatrixView src, MatrixView dst) {
  Eigen::Map<RowMatrix>(dst.data, dst.rows, dst.cols) +=
      Eigen::Map<const RowMatrix>(src.data, src.rows, src.cols);
}

MatrixView Rows(RowMatrix& m, int64_t rows, int64_t cols) { return {m.data(), rows, cols}; }

}  // namespace

TransformerBlock::TransformerBlock(ParamSet& params, const std::string& name, int64_t dim,
                                   int64_t mlp_dim, int group)
    : dim_(dim), mlp_dim_(mlp_dim),
      ln1_(params, name + ".ln_1", dim, group),
      ln2_(params, name + ".ln_2", dim, group),
      c_attn_(params, name + ".attn.c_attn", 1, dim, 3 * dim, group),
      attn_proj_(params, name + ".attn.c_proj", 1, dim, dim, group),
      c_fc_(params, name + ".mlp.c_fc", 1, dim, mlp_dim, group),
      mlp_proj_(params, name + ".mlp.c_proj", 1, mlp_dim, dim, group) {}

BlockCache TransformerBlock::MakeCache(int64_t max_rows, int64_t max_seq_len) const {
  BlockCache c;
  c.capacity = max_rows;
  for (RowMatrix* m : {&c.ln1, &c.att, &c.proj, &c.keep1, &c.x1, &c.ln2, &c.keep2, &c.y})
    m->resize(max_rows, dim_);
  c.qkv.resize(max_rows, 3 * dim_);
  c.h.resize(max_rows, mlp_dim_);
  c.ln1_stats = ln1_.MakeCache(max_rows);
  c.ln2_stats = ln2_.MakeCache(max_rows);
  c.attention = MakeAttentionCache(max_rows, max_seq_len);
  return c;
}

BlockScratch TransformerBlock::MakeScratch(int64_t max_rows) const {
  BlockScratch s;
  s.wide.resize(max_rows, std::max(mlp_dim_, 3 * dim_));
  s.d_b.resize(max_rows, dim_);
  s.d_c.resize(max_rows, dim_);
  return s;
}

void TransformerBlock::InitGpt2(int num_layers, Rng& rng) {
  ln1_.InitDefault();
  ln2_.InitDefault();
  const float proj_scale = 0.02f / std::sqrt(2.0f * static_cast<float>(num_layers));
  c_attn_.InitScaledNormal(0, 0.02f, rng);
  attn_proj_.InitScaledNormal(0, proj_scale, rng);
  c_fc_.InitScaledNormal(0, 0.02f, rng);
  mlp_proj_.InitScaledNormal(0, proj_scale, rng);
}

void TransformerBlock::Forward(const AttentionShape& shape, ConstMatrixView x,
                               std::span<const uint8_t> key_mask, const DropoutConfig& dropout,
                               uint64_t seed, BlockCache& cache) const {
  const int64_t n = shape.rows(), c = dim_;
  if (shape.dim != c || n > cache.capacity) {
    throw Error("nn: transformer block of width " + std::to_string(c) + " and capacity " +
                std::to_string(cache.capacity) + " called with width " +
                std::to_string(shape.dim) + " on " + std::to_string(n) + " rows");
  }
  CheckShape("TransformerBlock x", x, n, c);
  cache.shape = shape;
  cache.dropout = dropout;
  // ---- attention branch ----
  ln1_.Forward(x, Rows(cache.ln1, n, c), cache.ln1_stats);
  c_attn_.Forward(Rows(cache.ln1, n, c), n, Rows(cache.qkv, n, 3 * c));
  AttentionForward(shape, Rows(cache.qkv, n, 3 * c), key_mask, dropout, DropoutSeed(seed, 0, 0),
                   Rows(cache.att, n, c), cache.attention);
  attn_proj_.Forward(Rows(cache.att, n, c), n, Rows(cache.proj, n, c));
  DropoutForward(dropout, DropoutSeed(seed, 1, 0), Rows(cache.proj, n, c),
                 Rows(cache.proj, n, c), Rows(cache.keep1, n, c));
  MatrixView x1 = Rows(cache.x1, n, c);
  std::copy_n(x.data, n * c, x1.data);
  AddInPlace(Rows(cache.proj, n, c), x1);
  // ---- MLP branch ----
  ln2_.Forward(x1, Rows(cache.ln2, n, c), cache.ln2_stats);
  c_fc_.Forward(Rows(cache.ln2, n, c), n, Rows(cache.h, n, mlp_dim_));
  ActivationForward(Activation::kRelu, n * mlp_dim_, cache.h.data(), Exec::kParallel);
  MatrixView y = Rows(cache.y, n, c);
  mlp_proj_.Forward(Rows(cache.h, n, mlp_dim_), n, y);
  DropoutForward(dropout, DropoutSeed(seed, 2, 0), y, y, Rows(cache.keep2, n, c));
  AddInPlace(x1, y);
}

ConstMatrixView TransformerBlock::Output(const BlockCache& cache) const {
  return {cache.y.data(), cache.shape.rows(), dim_};
}

void TransformerBlock::Backward(ConstMatrixView x, ConstMatrixView d_y, BlockCache& cache,
                                BlockScratch& scratch, MatrixView d_x) {
  const int64_t n = cache.shape.rows(), c = dim_;
  CheckShape("TransformerBlock x", x, n, c);
  CheckShape("TransformerBlock d_y", d_y, n, c);
  CheckShape("TransformerBlock d_x", d_x, n, c);
  const DropoutConfig& dropout = cache.dropout;
  MatrixView d_b = Rows(scratch.d_b, n, c), d_c = Rows(scratch.d_c, n, c);
  // d_x holds d(x1) until the attention branch adds its part: the residual passes d_y on
  std::copy_n(d_y.data, n * c, d_x.data);
  // ---- MLP branch ----
  DropoutBackward(dropout, n * c, cache.keep2.data(), d_y.data, d_c.data);
  MatrixView d_h = Rows(scratch.wide, n, mlp_dim_);
  mlp_proj_.Backward(Rows(cache.h, n, mlp_dim_), d_c, n, 1.0f, true, &d_h);
  ActivationBackward(Activation::kRelu, n * mlp_dim_, cache.h.data(), d_h.data, d_h.data,
                     Exec::kParallel);
  c_fc_.Backward(Rows(cache.ln2, n, c), d_h, n, 1.0f, true, &d_c);
  ln2_.Backward(Rows(cache.x1, n, c), d_c, cache.ln2_stats, d_b);
  AddInPlace(d_b, d_x);
  // ---- attention branch ----
  DropoutBackward(dropout, n * c, cache.keep1.data(), d_x.data, d_c.data);
  attn_proj_.Backward(Rows(cache.att, n, c), d_c, n, 1.0f, true, &d_b);
  MatrixView d_qkv = Rows(scratch.wide, n, 3 * c);
  AttentionBackward(cache.shape, Rows(cache.qkv, n, 3 * c), dropout, d_b, cache.attention,
                    d_qkv);
  c_attn_.Backward(Rows(cache.ln1, n, c), d_qkv, n, 1.0f, true, &d_c);
  ln1_.Backward(x, d_c, cache.ln1_stats, d_b);
  AddInPlace(d_b, d_x);
}

}  // namespace apb::nn
