#include "nn/transformer.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

using testing::LeftPadMask;
using testing::RandomMatrix;

struct Stack {
  ParamSet params;
  Transformer net;
  Stack(const TransformerConfig& config) : net(params, "tf", config, params.AddGroup("g")) {
    params.Allocate();
  }
};

TEST(Transformer, StackBackwardMatchesFiniteDifferences) {
  const TransformerConfig config{6, 2, 10, 0.25f};
  const AttentionShape shape{2, 5, config.dim};
  Stack s(config);
  Rng rng(1);
  testing::FillNormal(s.params.values(), rng, 0.5);
  const int64_t n = shape.rows();
  RowMatrix x = RandomMatrix(n, config.dim, rng), c = RandomMatrix(n, config.dim, rng);
  RowMatrix dx(n, config.dim);
  const auto mask = LeftPadMask({5, 3}, shape.seq_len);
  TransformerCache cache = s.net.MakeCache(n, shape.seq_len);
  auto loss = [&] {
    s.net.Forward(shape, View(x), mask, true, 21, cache);
    return testing::Dot(s.net.Output(cache), c);
  };
  loss();
  s.net.Backward(View(x), View(c), cache, View(dx));
  testing::GradCheck opt;
  opt.max_checks = 600;
  testing::ExpectGradient(s.params.values(), s.params.grads(), loss, opt, "params");
  testing::ExpectGradient({x.data(), size_t(x.size())}, {dx.data(), size_t(dx.size())}, loss, opt,
                          "d_x");
}

// Padded and future tokens change no valid earlier output, through every layer.
TEST(Transformer, PaddedAndFutureInputsDoNotReachValidOutputs) {
  const TransformerConfig config{8, 3, 16, 0.0f};
  const AttentionShape shape{2, 6, config.dim};
  Stack s(config);
  Rng rng(2);
  testing::FillNormal(s.params.values(), rng, 0.5);
  const int64_t n = shape.rows();
  RowMatrix x = RandomMatrix(n, config.dim, rng);
  const auto mask = LeftPadMask({6, 2}, shape.seq_len);  // rows 6..9 padded
  TransformerCache cache = s.net.MakeCache(n, shape.seq_len);
  s.net.Forward(shape, View(x), mask, false, 0, cache);
  const RowMatrix base = Eigen::Map<const RowMatrix>(s.net.Output(cache).data, n, config.dim);
  auto changed_rows = [&](int64_t row) {
    RowMatrix y = x;
    y.row(row).array() += 2.0f;
    s.net.Forward(shape, View(y), mask, false, 0, cache);
    std::vector<int64_t> rows;
    for (int64_t r = 0; r < n; ++r)
      for (int64_t i = 0; i < config.dim; ++i)
        if (s.net.Output(cache).Row(r)[i] != base(r, i)) {
          rows.push_back(r);
          break;
        }
    return rows;
  };
  EXPECT_EQ(changed_rows(7), std::vector<int64_t>({7}));  // a padded token: only itself
  EXPECT_EQ(changed_rows(3), std::vector<int64_t>({3, 4, 5}));  // a token: itself and later
  EXPECT_EQ(changed_rows(10), std::vector<int64_t>({10, 11}));
}

TEST(Transformer, DropoutOffAtEvaluationAndSeededInTraining) {
  const TransformerConfig config{8, 2, 16, 0.1f};
  const AttentionShape shape{3, 4, config.dim};
  Stack s(config);
  Rng rng(3);
  s.net.InitGpt2(rng);
  RowMatrix x = RandomMatrix(shape.rows(), config.dim, rng);
  TransformerCache cache = s.net.MakeCache(shape.rows(), shape.seq_len);
  auto run = [&](bool training, uint64_t seed) {
    s.net.Forward(shape, View(x), {}, training, seed, cache);
    ConstMatrixView y = s.net.Output(cache);
    return std::vector<float>(y.data, y.data + y.rows * y.cols);
  };
  EXPECT_TRUE(testing::BitEqual(run(false, 1), run(false, 2)));
  EXPECT_TRUE(testing::BitEqual(run(true, 1), run(true, 1)));
  EXPECT_FALSE(testing::BitEqual(run(true, 1), run(true, 2)));
  EXPECT_FALSE(testing::BitEqual(run(true, 1), run(false, 1)));
}

TEST(Transformer, BitIdenticalOnOneAndTwoThreads) {
  const TransformerConfig config{64, 2, 256, 0.1f};
  const AttentionShape shape{12, 30, config.dim};
  std::vector<float> result[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    Stack s(config);
    Rng rng(4);
    s.net.InitGpt2(rng);
    const int64_t n = shape.rows();
    RowMatrix x = RandomMatrix(n, config.dim, rng), d = RandomMatrix(n, config.dim, rng);
    RowMatrix dx(n, config.dim);
    std::vector<int> valid;
    for (int b = 0; b < shape.batch; ++b) valid.push_back(1 + (b * 11) % shape.seq_len);
    const auto mask = LeftPadMask(valid, shape.seq_len);
    TransformerCache cache = s.net.MakeCache(n, shape.seq_len);
    s.net.Forward(shape, View(x), mask, true, 5, cache);
    s.net.Backward(View(x), View(d), cache, View(dx));
    auto& r = result[threads - 1];
    r.assign(s.params.grads().begin(), s.params.grads().end());
    r.insert(r.end(), dx.data(), dx.data() + dx.size());
    ConstMatrixView y = s.net.Output(cache);
    r.insert(r.end(), y.data, y.data + y.rows * y.cols);
  }
  EXPECT_TRUE(testing::BitEqual(result[0], result[1]));
}

TEST(Transformer, ConfigErrorsNameTheField) {
  ParamSet params;
  const int g = params.AddGroup("g");
  try {
    Transformer t(params, "tf", TransformerConfig{128, 0, 512, 0.1f}, g);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("num_layers"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Transformer(params, "tf2", TransformerConfig{128, 3, 512, 1.0f}, g), Error);
}

}  // namespace
}  // namespace apb::nn
