#include "nn/flat_ops.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "common/error.h"
#include "test_util.h"

namespace apb::nn {
namespace {

TEST(FlatOps, MatchHandComputation) {
  const std::vector<float> x = {1.0f,  -2.0f, 0.5f, 3.0f, -1.5f,  2.0f,
                                0.25f, -4.0f, 1.0f, 7.0f, -0.125f};
  std::vector<float> y = {0.5f, 1.0f, -3.0f, 2.0f, 2.0f, -1.0f, 8.0f, 0.5f, -2.0f, 1.0f, 4.0f};
  double dot = 0, sq = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    dot += double(x[i]) * y[i];
    sq += double(x[i]) * x[i];
  }
  EXPECT_DOUBLE_EQ(Dot(x, y), dot);  // small integers and halves: exact in any order
  EXPECT_DOUBLE_EQ(Norm(x), std::sqrt(sq));
  std::vector<float> want = y;
  for (size_t i = 0; i < x.size(); ++i) want[i] = y[i] + 0.5f * x[i];
  Axpy(0.5f, x, y);
  EXPECT_EQ(y, want);
  Scale(-2.0f, y);
  for (size_t i = 0; i < x.size(); ++i) EXPECT_EQ(y[i], -2.0f * want[i]);
}

// Double accumulation: a sum that float accumulation gets visibly wrong.
TEST(FlatOps, DotAccumulatesInDouble) {
  std::vector<float> x(1 << 20, 1.0f), y(1 << 20, 1.0f);
  x[0] = 1e8f;  // float: 1e8 + 1 == 1e8, so a float sum would lose every later term
  EXPECT_DOUBLE_EQ(Dot(x, y), 1e8 + double((1 << 20) - 1));
}

// Same bits for one and two threads, on a length that exercises the lane tail and the split.
TEST(FlatOps, BitIdenticalOnOneAndTwoThreads) {
  Rng rng(3);
  std::vector<float> x(200003), y0(200003);
  testing::FillNormal(x, rng);
  testing::FillNormal(y0, rng);
  double dots[2];
  std::vector<float> ys[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    std::vector<float> y = y0;
    Axpy(0.3f, x, y);
    Scale(1.7f, y);
    dots[threads - 1] = Dot(x, y);
    ys[threads - 1] = y;
  }
  EXPECT_EQ(dots[0], dots[1]);
  EXPECT_TRUE(testing::BitEqual(ys[0], ys[1]));
}

TEST(FlatOps, RejectMismatchedSizes) {
  std::vector<float> a(3), b(4);
  EXPECT_THROW(Dot(a, b), Error);
  EXPECT_THROW(Axpy(1.0f, a, b), Error);
}

}  // namespace
}  // namespace apb::nn
