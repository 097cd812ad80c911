#include "nn/dropout.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

TEST(Dropout, KeepsExpectationAndDropsAboutP) {
  const int64_t rows = 400, cols = 250;
  const DropoutConfig config{0.1f, true};
  RowMatrix x = RowMatrix::Constant(rows, cols, 2.0f), y(rows, cols), keep(rows, cols);
  DropoutForward(config, DropoutSeed(7, 0, 0), View(x), View(y), View(keep));
  double sum = 0;
  int64_t zeros = 0;
  for (int64_t i = 0; i < y.size(); ++i) {
    sum += y.data()[i];
    zeros += y.data()[i] == 0.0f;
    ASSERT_TRUE(y.data()[i] == 0.0f || std::abs(y.data()[i] - 2.0f / 0.9f) < 1e-6) << i;
  }
  const double n = double(y.size());
  // 100 000 Bernoulli(0.1) draws: the standard deviation of the drop fraction is 0.00095
  EXPECT_NEAR(zeros / n, 0.1, 0.005);
  EXPECT_NEAR(sum / n, 2.0, 0.012);
}

TEST(Dropout, OffAtEvaluationAndAtZeroP) {
  Rng rng(1);
  RowMatrix x = testing::RandomMatrix(13, 9, rng), y(13, 9), keep(13, 9), d(13, 9);
  for (DropoutConfig config : {DropoutConfig{0.5f, false}, DropoutConfig{0.0f, true}}) {
    y.setZero();
    DropoutForward(config, 123, View(x), View(y), View(keep));
    EXPECT_TRUE(testing::BitEqual({x.data(), size_t(x.size())}, {y.data(), size_t(y.size())}));
    DropoutBackward(config, x.size(), keep.data(), x.data(), d.data());
    EXPECT_TRUE(testing::BitEqual({x.data(), size_t(x.size())}, {d.data(), size_t(d.size())}));
  }
}

TEST(Dropout, BackwardScalesLikeForward) {
  const DropoutConfig config{0.3f, true};
  Rng rng(2);
  RowMatrix x = testing::RandomMatrix(6, 5, rng), y(6, 5), keep(6, 5), dx(6, 5);
  RowMatrix c = testing::RandomMatrix(6, 5, rng);
  auto loss = [&] {
    DropoutForward(config, 99, View(x), View(y), View(keep));
    return testing::Dot(View(y), c);
  };
  loss();
  DropoutBackward(config, c.size(), keep.data(), c.data(), dx.data());
  testing::ExpectGradient({x.data(), size_t(x.size())}, {dx.data(), size_t(dx.size())}, loss, {},
                          "d_x");
}

TEST(Dropout, MaskDependsOnSeedAndRowOnly) {
  const DropoutConfig config{0.5f, true};
  const int64_t rows = 300, cols = 40;
  RowMatrix x = RowMatrix::Ones(rows, cols);
  std::vector<float> mask[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    RowMatrix y(rows, cols), keep(rows, cols);
    DropoutForward(config, 5, View(x), View(y), View(keep));
    mask[threads - 1].assign(keep.data(), keep.data() + keep.size());
  }
  EXPECT_TRUE(testing::BitEqual(mask[0], mask[1]));
  // the first 10 rows of a larger call equal a call on those rows alone
  RowMatrix y(10, cols), keep(10, cols);
  DropoutForward(config, 5, {x.data(), 10, cols}, View(y), View(keep));
  EXPECT_TRUE(testing::BitEqual({keep.data(), size_t(keep.size())},
                                {mask[0].data(), size_t(keep.size())}));
  // another seed, another mask
  DropoutForward(config, 6, {x.data(), 10, cols}, View(y), View(keep));
  EXPECT_FALSE(testing::BitEqual({keep.data(), size_t(keep.size())},
                                 {mask[0].data(), size_t(keep.size())}));
  EXPECT_NE(DropoutSeed(1, 2, 3), DropoutSeed(1, 2, 4));
  EXPECT_NE(DropoutSeed(1, 2, 3), DropoutSeed(1, 3, 3));
}

TEST(Dropout, RejectsPOutsideRange) {
  RowMatrix x = RowMatrix::Ones(2, 2), y(2, 2), keep(2, 2);
  EXPECT_THROW(DropoutForward({1.0f, true}, 1, View(x), View(y), View(keep)), Error);
  EXPECT_THROW(DropoutForward({-0.1f, true}, 1, View(x), View(y), View(keep)), Error);
}

}  // namespace
}  // namespace apb::nn
