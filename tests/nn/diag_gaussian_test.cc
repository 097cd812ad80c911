#include "nn/diag_gaussian.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

constexpr int64_t kRows = 6, kDim = 3;

// log of prod_j (2 pi sigma^2)^(-1/2) exp(-(x - mu)^2 / (2 sigma^2)), in double, by hand.
double HandLogDensity(const float* x, const float* mu, const float* log_sigma, int64_t dim) {
  double density = 1.0;
  for (int64_t j = 0; j < dim; ++j) {
    const double sigma = std::exp(double(log_sigma[j]));
    const double z = (x[j] - mu[j]) / sigma;
    density *= std::exp(-0.5 * z * z) / (std::sqrt(2 * std::numbers::pi) * sigma);
  }
  return std::log(density);
}

// One case per log-std broadcast: per row, per task (3 tasks of 2 rows), one shared vector.
class GaussianBroadcastTest : public ::testing::TestWithParam<int64_t> {};

TEST_P(GaussianBroadcastTest, LogProbMatchesHandComputation) {
  const int64_t ls_rows = GetParam();
  Rng rng(51);
  RowMatrix mean = RandomMatrix(kRows, kDim, rng), log_std = RandomMatrix(ls_rows, kDim, rng, 0.5);
  RowMatrix x = RandomMatrix(kRows, kDim, rng), logp(kRows, 1);
  GaussianLogProb({View(mean), View(log_std)}, View(x), View(logp));
  for (int64_t r = 0; r < kRows; ++r) {
    const float* ls = log_std.data() + (r / (kRows / ls_rows)) * kDim;
    EXPECT_NEAR(logp(r, 0), HandLogDensity(&x(r, 0), &mean(r, 0), ls, kDim), 1e-5) << r;
  }
}

TEST_P(GaussianBroadcastTest, LogProbBackwardMatchesFiniteDifferences) {
  const int64_t ls_rows = GetParam();
  Rng rng(52);
  RowMatrix mean = RandomMatrix(kRows, kDim, rng), log_std = RandomMatrix(ls_rows, kDim, rng, 0.5);
  RowMatrix x = RandomMatrix(kRows, kDim, rng), c = RandomMatrix(kRows, 1, rng), logp(kRows, 1);
  auto loss = [&] {
    GaussianLogProb({View(mean), View(log_std)}, View(x), View(logp));
    return testing::Dot(View(logp), c);
  };
  RowMatrix d_mean = RowMatrix::Zero(kRows, kDim), d_ls = RowMatrix::Zero(ls_rows, kDim);
  RowMatrix d_x = RowMatrix::Zero(kRows, kDim);
  GaussianLogProbBackward({View(mean), View(log_std)}, View(x), View(c), {View(d_mean), View(d_ls)},
                          View(d_x));
  auto span = [](RowMatrix& m) { return std::span<float>(m.data(), m.size()); };
  testing::ExpectGradient(span(mean), span(d_mean), loss, {}, "d_mean");
  testing::ExpectGradient(span(log_std), span(d_ls), loss, {}, "d_log_std");
  testing::ExpectGradient(span(x), span(d_x), loss, {}, "d_x");
}

TEST_P(GaussianBroadcastTest, ReparameterisedSampleBackwardMatchesFiniteDifferences) {
  const int64_t ls_rows = GetParam();
  Rng rng(53);
  RowMatrix mean = RandomMatrix(kRows, kDim, rng), log_std = RandomMatrix(ls_rows, kDim, rng, 0.5);
  RowMatrix eps = RandomMatrix(kRows, kDim, rng), c = RandomMatrix(kRows, kDim, rng);
  RowMatrix x(kRows, kDim);
  auto loss = [&] {
    GaussianSample({View(mean), View(log_std)}, View(eps), View(x));
    return testing::Dot(View(x), c);
  };
  loss();
  for (int64_t r = 0; r < kRows; ++r)  // x = mean + std * eps, by hand
    for (int64_t j = 0; j < kDim; ++j)
      EXPECT_NEAR(x(r, j), mean(r, j) + std::exp(log_std(r / (kRows / ls_rows), j)) * eps(r, j),
                  1e-6);
  RowMatrix d_mean = RowMatrix::Zero(kRows, kDim), d_ls = RowMatrix::Zero(ls_rows, kDim);
  GaussianSampleBackward({View(mean), View(log_std)}, View(eps), View(c),
                         {View(d_mean), View(d_ls)});
  auto span = [](RowMatrix& m) { return std::span<float>(m.data(), m.size()); };
  testing::ExpectGradient(span(mean), span(d_mean), loss, {}, "d_mean");
  testing::ExpectGradient(span(log_std), span(d_ls), loss, {}, "d_log_std");
}

TEST_P(GaussianBroadcastTest, EntropyAndItsBackward) {
  const int64_t ls_rows = GetParam();
  Rng rng(54);
  RowMatrix log_std = RandomMatrix(ls_rows, kDim, rng, 0.5), c = RandomMatrix(kRows, 1, rng);
  RowMatrix ent(kRows, 1);
  auto loss = [&] {
    GaussianEntropy(View(log_std), View(ent));
    return testing::Dot(View(ent), c);
  };
  loss();
  for (int64_t r = 0; r < kRows; ++r) {
    double want = 0;  // sum_j log(sigma_j sqrt(2 pi e))
    for (int64_t j = 0; j < kDim; ++j)
      want += std::log(std::exp(double(log_std(r / (kRows / ls_rows), j))) *
                       std::sqrt(2 * std::numbers::pi * std::numbers::e));
    EXPECT_NEAR(ent(r, 0), want, 1e-6);
  }
  RowMatrix d_ls = RowMatrix::Zero(ls_rows, kDim);
  GaussianEntropyBackward(View(log_std), View(c), View(d_ls));
  testing::ExpectGradient({log_std.data(), size_t(log_std.size())},
                          {d_ls.data(), size_t(d_ls.size())}, loss, {}, "d_log_std");
}

INSTANTIATE_TEST_SUITE_P(Broadcasts, GaussianBroadcastTest, ::testing::Values(kRows, 3, 1));

// The closed-form entropy against -E[log p(x)] over 200 000 samples (4 standard errors).
TEST(DiagGaussian, EntropyMatchesMonteCarlo) {
  const int64_t n = 200000, dim = 3;
  const float ls_values[dim] = {-0.7f, 0.2f, 1.1f};
  RowMatrix log_std(1, dim), mean = RowMatrix::Constant(n, dim, 0.3f);
  for (int64_t j = 0; j < dim; ++j) log_std(0, j) = ls_values[j];
  RowMatrix eps(n, dim), x(n, dim), logp(n, 1), ent(1, 1);
  Rng stream(55);
  SampleStandardNormal({&stream, 1}, View(eps));
  GaussianSample({View(mean), View(log_std)}, View(eps), View(x));
  GaussianLogProb({View(mean), View(log_std)}, View(x), View(logp));
  double sum = 0, sq = 0;
  for (int64_t i = 0; i < n; ++i) {
    sum += -logp(i, 0);
    sq += double(logp(i, 0)) * logp(i, 0);
  }
  const double mc = sum / n, se = std::sqrt((sq / n - mc * mc) / n);
  GaussianEntropy(View(log_std), View(ent));
  EXPECT_NEAR(ent(0, 0), mc, 4 * se);
  EXPECT_GT(se, 0.0);
  EXPECT_LT(se, 0.01);
}

// Stream s fills rows [s n, (s + 1) n) row after row with its own Normal() draws.
TEST(DiagGaussian, SampleStandardNormalFollowsTheStreamRule) {
  for (int64_t streams : {int64_t{6}, int64_t{2}, int64_t{1}}) {
    std::vector<Rng> rngs;
    for (int64_t s = 0; s < streams; ++s) rngs.emplace_back(56, s);
    RowMatrix eps(6, 4);
    SampleStandardNormal(rngs, View(eps));
    const int64_t per = 6 / streams;
    for (int64_t s = 0; s < streams; ++s) {
      Rng ref(56, s);
      for (int64_t i = 0; i < per * 4; ++i)
        ASSERT_EQ(eps.data()[s * per * 4 + i], static_cast<float>(ref.Normal())) << s << " " << i;
      EXPECT_EQ(rngs[s].State(), ref.State());
    }
  }
  std::vector<Rng> four(4);
  RowMatrix eps(6, 4);
  EXPECT_THROW(SampleStandardNormal(four, View(eps)), Error);
}

// Sampling, log-prob and the shared log-std's gradient sum over many rows: same bits on one
// and two threads.
TEST(DiagGaussian, BitIdenticalOnOneAndTwoThreads) {
  const int64_t rows = 3000, dim = 4;
  std::vector<float> result[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    Rng rng(57);
    RowMatrix mean = RandomMatrix(rows, dim, rng), log_std = RandomMatrix(1, dim, rng, 0.3);
    std::vector<Rng> streams;
    for (int64_t s = 0; s < rows; ++s) streams.emplace_back(58, s);
    RowMatrix eps(rows, dim), x(rows, dim), logp(rows, 1), c = RandomMatrix(rows, 1, rng);
    SampleStandardNormal(streams, View(eps));
    GaussianSample({View(mean), View(log_std)}, View(eps), View(x));
    GaussianLogProb({View(mean), View(log_std)}, View(x), View(logp));
    RowMatrix d_mean = RowMatrix::Zero(rows, dim), d_ls = RowMatrix::Zero(1, dim);
    GaussianLogProbBackward({View(mean), View(log_std)}, View(x), View(c),
                            {View(d_mean), View(d_ls)}, MatrixView{});
    auto& r = result[threads - 1];
    r.assign(x.data(), x.data() + x.size());
    r.insert(r.end(), logp.data(), logp.data() + rows);
    r.insert(r.end(), d_mean.data(), d_mean.data() + d_mean.size());
    r.insert(r.end(), d_ls.data(), d_ls.data() + dim);
  }
  EXPECT_TRUE(testing::BitEqual(result[0], result[1]));
}

// Backward accumulates: two calls give twice one call; null outputs are skipped.
TEST(DiagGaussian, BackwardAccumulatesAndSkipsNullOutputs) {
  Rng rng(59);
  RowMatrix mean = RandomMatrix(4, 2, rng), log_std = RandomMatrix(2, 2, rng);
  RowMatrix x = RandomMatrix(4, 2, rng), c = RandomMatrix(4, 1, rng);
  RowMatrix once = RowMatrix::Zero(2, 2), twice = RowMatrix::Zero(2, 2);
  const DiagGaussian g{View(mean), View(log_std)};
  GaussianLogProbBackward(g, View(x), View(c), {MatrixView{}, View(once)}, MatrixView{});
  GaussianLogProbBackward(g, View(x), View(c), {MatrixView{}, View(twice)}, MatrixView{});
  GaussianLogProbBackward(g, View(x), View(c), {MatrixView{}, View(twice)}, MatrixView{});
  for (int64_t i = 0; i < 4; ++i) EXPECT_FLOAT_EQ(twice.data()[i], 2 * once.data()[i]);
}

TEST(DiagGaussian, RejectsBadShapes) {
  RowMatrix mean(6, 2), ls4(4, 2), ls_wide(1, 3), x(6, 2), logp(6, 1), logp_bad(5, 1);
  EXPECT_THROW(GaussianLogProb({View(mean), View(ls4)}, View(x), View(logp)), Error);  // 4 ∤ 6
  EXPECT_THROW(GaussianLogProb({View(mean), View(ls_wide)}, View(x), View(logp)), Error);
  RowMatrix ls1 = RowMatrix::Zero(1, 2);
  EXPECT_THROW(GaussianLogProb({View(mean), View(ls1)}, View(x), View(logp_bad)), Error);
}

}  // namespace
}  // namespace apb::nn
