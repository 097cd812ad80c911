#include "nn/gaussian_head.h"

#include <gtest/gtest.h>

#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

TEST(GaussianHead, SplitClampsAndJoinMasksTheClampedGradient) {
  RowMatrix out(2, 4);
  // clang-format off
  out << 0.5f, -1.0f, 3.0f, -25.0f,  // log-std 3 and -25 outside [-20, 2]
         2.0f,  4.0f, 2.0f, -20.0f;  // the bounds themselves: inside (torch.clamp)
  // clang-format on
  RowMatrix mean(2, 2), log_std(2, 2), d_out(2, 4);
  const LogStdBounds b;
  SplitMeanLogStd(View(out), b, View(mean), View(log_std));
  EXPECT_EQ(mean(0, 1), -1.0f);
  EXPECT_EQ(log_std(0, 0), 2.0f);
  EXPECT_EQ(log_std(0, 1), -20.0f);
  EXPECT_EQ(log_std(1, 0), 2.0f);
  RowMatrix d_mean(2, 2), d_ls(2, 2);
  d_mean << 1, 2, 3, 4;
  d_ls << 5, 6, 7, 8;
  JoinMeanLogStdGrad(View(out), b, View(d_mean), View(d_ls), View(d_out));
  RowMatrix want(2, 4);
  // clang-format off
  want << 1, 2, 0, 0,
          3, 4, 7, 8;
  // clang-format on
  EXPECT_TRUE(d_out == want);
}

// The split-and-clamp as a function of the raw output, against finite differences (entries
// away from the bounds, where the derivative is 0 or 1).
TEST(GaussianHead, JoinMatchesFiniteDifferences) {
  Rng rng(81);
  RowMatrix out = testing::RandomMatrix(5, 6, rng, 3.0);
  const LogStdBounds b{-1.5f, 1.0f};
  for (int64_t i = 0; i < out.size(); ++i)  // keep off the kinks
    if (std::abs(out.data()[i] - b.min) < 0.05f || std::abs(out.data()[i] - b.max) < 0.05f)
      out.data()[i] += 0.2f;
  RowMatrix cm = testing::RandomMatrix(5, 3, rng), cl = testing::RandomMatrix(5, 3, rng);
  RowMatrix mean(5, 3), log_std(5, 3), d_out(5, 6);
  auto loss = [&] {
    SplitMeanLogStd(View(out), b, View(mean), View(log_std));
    return testing::Dot(View(mean), cm) + testing::Dot(View(log_std), cl);
  };
  JoinMeanLogStdGrad(View(out), b, View(cm), View(cl), View(d_out));
  testing::ExpectGradient({out.data(), size_t(out.size())}, {d_out.data(), size_t(d_out.size())},
                          loss, {}, "d_out");
}

TEST(GaussianHead, ClampOfAStateIndependentLogStd) {
  RowMatrix raw(1, 3), ls(1, 3), d_raw = RowMatrix::Zero(1, 3), d_ls = RowMatrix::Ones(1, 3);
  raw << -20.0f, -13.0f, 0.5f;
  const LogStdBounds min_std_1e6{-13.815511f, 20.0f};  // pytorch-maml-rl: std >= 1e-6
  ClampLogStd(View(raw), min_std_1e6, View(ls));
  EXPECT_FLOAT_EQ(ls(0, 0), -13.815511f);
  EXPECT_EQ(ls(0, 1), -13.0f);
  ClampLogStdBackward(View(raw), min_std_1e6, View(d_ls), View(d_raw));
  ClampLogStdBackward(View(raw), min_std_1e6, View(d_ls), View(d_raw));  // accumulates
  EXPECT_EQ(d_raw(0, 0), 0.0f);
  EXPECT_EQ(d_raw(0, 1), 2.0f);
  EXPECT_EQ(d_raw(0, 2), 2.0f);
  EXPECT_THROW((LogStdBounds{1.0f, 0.0f}.Validate()), Error);
}

TEST(GaussianHead, RejectsBadShapes) {
  RowMatrix out(2, 5), mean(2, 2), log_std(2, 2);
  EXPECT_THROW(SplitMeanLogStd(View(out), {}, View(mean), View(log_std)), Error);
}

}  // namespace
}  // namespace apb::nn
