#include "nn/layer_norm.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

TEST(LayerNorm, ForwardMatchesHandComputation) {
  ParamSet params;
  LayerNorm ln(params, "ln", 4, params.AddGroup("g"));
  params.Allocate();
  const float gain[4] = {1.0f, 2.0f, 0.5f, -1.0f}, bias[4] = {0.0f, 1.0f, 0.0f, 2.0f};
  std::copy_n(gain, 4, ln.Weight());
  std::copy_n(bias, 4, ln.Bias());
  RowMatrix x(1, 4), y(1, 4);
  x << 1, 2, 3, 4;  // mean 2.5, biased variance 1.25, rstd 1 / sqrt(1.25 + 1e-5)
  LayerNormCache cache = ln.MakeCache(1);
  ln.Forward(View(x), View(y), cache);
  // normalised row (-1.341641, -0.447214, 0.447214, 1.341641), then * gain + bias
  const float want[4] = {-1.341641f, 0.105573f, 0.223607f, 0.658359f};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(y(0, i), want[i], 1e-5) << i;
  EXPECT_NEAR(cache.mean[0], 2.5f, 1e-7);
  EXPECT_NEAR(cache.rstd[0], 0.894423f, 1e-5);
}

TEST(LayerNorm, BackwardMatchesFiniteDifferences) {
  const int64_t rows = 5, dim = 7;
  ParamSet params;
  LayerNorm ln(params, "ln", dim, params.AddGroup("g"));
  params.Allocate();
  Rng rng(1);
  testing::FillNormal(params.values(), rng);  // gain and bias away from 1 / 0
  RowMatrix x = RandomMatrix(rows, dim, rng), c = RandomMatrix(rows, dim, rng);
  RowMatrix y(rows, dim), dx(rows, dim);
  LayerNormCache cache = ln.MakeCache(rows + 3);
  auto loss = [&] {
    ln.Forward(View(x), View(y), cache);
    return testing::Dot(View(y), c);
  };
  loss();
  ln.Backward(View(x), View(c), cache, View(dx));
  testing::ExpectGradient(params.values(), params.grads(), loss, {}, "params");
  testing::ExpectGradient({x.data(), size_t(x.size())}, {dx.data(), size_t(dx.size())}, loss, {},
                          "d_x");
}

TEST(LayerNorm, GradientsAccumulateAndFrozenGroupSkipsThem) {
  ParamSet params;
  const int g = params.AddGroup("g");
  LayerNorm ln(params, "ln", 3, g);
  params.Allocate();
  ln.InitDefault();
  Rng rng(2);
  RowMatrix x = RandomMatrix(4, 3, rng), dy = RandomMatrix(4, 3, rng), y(4, 3), dx(4, 3);
  LayerNormCache cache = ln.MakeCache(4);
  ln.Forward(View(x), View(y), cache);
  ln.Backward(View(x), View(dy), cache, View(dx));
  const std::vector<float> once(params.grads().begin(), params.grads().end());
  ln.Backward(View(x), View(dy), cache, View(dx));
  for (size_t i = 0; i < once.size(); ++i) EXPECT_FLOAT_EQ(params.grads()[i], 2 * once[i]);
  params.ZeroGrad();
  params.SetFrozen(g, true);
  ln.Backward(View(x), View(dy), cache, View(dx));
  for (float v : params.grads()) EXPECT_EQ(v, 0.0f);
}

TEST(LayerNorm, BitIdenticalOnOneAndTwoThreads) {
  const int64_t rows = 700, dim = 128;
  std::vector<float> result[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    ParamSet params;
    LayerNorm ln(params, "ln", dim, params.AddGroup("g"));
    params.Allocate();
    Rng rng(3);
    testing::FillNormal(params.values(), rng);
    RowMatrix x = RandomMatrix(rows, dim, rng), dy = RandomMatrix(rows, dim, rng);
    RowMatrix y(rows, dim), dx(rows, dim);
    LayerNormCache cache = ln.MakeCache(rows);
    ln.Forward(View(x), View(y), cache);
    ln.Backward(View(x), View(dy), cache, View(dx));
    auto& r = result[threads - 1];
    r.assign(params.grads().begin(), params.grads().end());
    r.insert(r.end(), y.data(), y.data() + y.size());
    r.insert(r.end(), dx.data(), dx.data() + dx.size());
  }
  EXPECT_TRUE(testing::BitEqual(result[0], result[1]));
}

TEST(LayerNorm, RejectsRowsBeyondCapacity) {
  ParamSet params;
  LayerNorm ln(params, "ln", 3, params.AddGroup("g"));
  params.Allocate();
  RowMatrix x(5, 3), y(5, 3);
  x.setZero();
  LayerNormCache cache = ln.MakeCache(4);
  EXPECT_THROW(ln.Forward(View(x), View(y), cache), Error);
}

}  // namespace
}  // namespace apb::nn
