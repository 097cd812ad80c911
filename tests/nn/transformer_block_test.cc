#include "nn/transformer_block.h"

#include <gtest/gtest.h>

#include <vector>

#include "nn/activation.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::LeftPadMask;
using testing::RandomMatrix;

// Weights large enough that every branch matters (GPT-2's 0.02 would hide a wrong branch
// under the residual's identity).
void RandomWeights(ParamSet& params, Rng& rng) { testing::FillNormal(params.values(), rng, 0.5); }

class BlockGradTest : public ::testing::TestWithParam<bool> {};

TEST_P(BlockGradTest, BackwardMatchesFiniteDifferences) {
  const DropoutConfig dropout{GetParam() ? 0.2f : 0.0f, true};
  const AttentionShape shape{2, 4, 6};
  ParamSet params;
  TransformerBlock block(params, "b", shape.dim, 12, params.AddGroup("g"));
  params.Allocate();
  Rng rng(1);
  RandomWeights(params, rng);
  const int64_t n = shape.rows();
  RowMatrix x = RandomMatrix(n, shape.dim, rng), c = RandomMatrix(n, shape.dim, rng);
  RowMatrix dx(n, shape.dim);
  const auto mask = LeftPadMask({4, 2}, shape.seq_len);
  BlockCache cache = block.MakeCache(n, shape.seq_len);
  BlockScratch scratch = block.MakeScratch(n);
  auto loss = [&] {
    block.Forward(shape, View(x), mask, dropout, 11, cache);
    return testing::Dot(block.Output(cache), c);
  };
  loss();
  block.Backward(View(x), View(c), cache, scratch, View(dx));
  testing::GradCheck opt;
  opt.max_checks = 400;
  opt.eps = 2e-3;  // one-sided differences of a 48-output float loss agree better at a larger step
  testing::ExpectGradient(params.values(), params.grads(), loss, opt, "params");
  testing::ExpectGradient({x.data(), size_t(x.size())}, {dx.data(), size_t(dx.size())}, loss, opt,
                          "d_x");
}

INSTANTIATE_TEST_SUITE_P(Dropout, BlockGradTest, ::testing::Bool());

// The naive oracle: the block composed from triple loops (no dropout).
TEST(TransformerBlock, ForwardMatchesNaiveComposition) {
  const AttentionShape shape{1, 3, 4};
  const int64_t mlp = 8, n = shape.rows(), c = shape.dim;
  ParamSet params;
  TransformerBlock block(params, "b", c, mlp, params.AddGroup("g"));
  params.Allocate();
  Rng rng(2);
  RandomWeights(params, rng);
  RowMatrix x = RandomMatrix(n, c, rng);
  BlockCache cache = block.MakeCache(n, shape.seq_len);
  block.Forward(shape, View(x), {}, {}, 0, cache);
  auto tensor = [&](const char* name) {
    const int t = params.FindTensor(std::string("b.") + name);
    EXPECT_GE(t, 0) << name;
    return params.Value(t);
  };
  auto layer_norm = [&](const RowMatrix& in, const char* name) {
    RowMatrix out(in.rows(), in.cols());
    const float* w = tensor((std::string(name) + ".weight").c_str());
    const float* b = tensor((std::string(name) + ".bias").c_str());
    for (int64_t r = 0; r < in.rows(); ++r) {
      double mean = 0, var = 0;
      for (int64_t i = 0; i < in.cols(); ++i) mean += in(r, i) / double(in.cols());
      for (int64_t i = 0; i < in.cols(); ++i) var += (in(r, i) - mean) * (in(r, i) - mean);
      const double rstd = 1.0 / std::sqrt(var / in.cols() + 1e-5);
      for (int64_t i = 0; i < in.cols(); ++i)
        out(r, i) = float((in(r, i) - mean) * rstd * w[i] + b[i]);
    }
    return out;
  };
  auto affine = [&](const RowMatrix& in, const char* name, int64_t out) {
    return testing::NaiveAffine(in, tensor((std::string(name) + ".weight").c_str()),
                                tensor((std::string(name) + ".bias").c_str()), out);
  };
  const RowMatrix qkv = affine(layer_norm(x, "ln_1"), "attn.c_attn", 3 * c);
  RowMatrix att = RowMatrix::Zero(n, c);
  for (int64_t t = 0; t < n; ++t) {
    std::vector<double> w(t + 1);
    double sum = 0;
    for (int64_t u = 0; u <= t; ++u) {
      double dot = 0;
      for (int64_t i = 0; i < c; ++i) dot += double(qkv(t, i)) * qkv(u, c + i);
      w[u] = std::exp(dot / std::sqrt(double(c)));
      sum += w[u];
    }
    for (int64_t u = 0; u <= t; ++u)
      for (int64_t i = 0; i < c; ++i) att(t, i) += float(w[u] / sum * qkv(u, 2 * c + i));
  }
  const RowMatrix x1 = x + affine(att, "attn.c_proj", c);
  RowMatrix h = affine(layer_norm(x1, "ln_2"), "mlp.c_fc", mlp).cwiseMax(0.0f);
  const RowMatrix want = x1 + affine(h, "mlp.c_proj", c);
  testing::ExpectNear(block.Output(cache), View(want), 1e-5, "y");
}

}  // namespace
}  // namespace apb::nn
