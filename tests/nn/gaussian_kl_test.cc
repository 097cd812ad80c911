#include "nn/gaussian_kl.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

constexpr int64_t kRows = 6, kDim = 3;

// KL(p ‖ q) by hand, in the textbook form 1/2 [tr(Σq⁻¹Σp) + Δᵀ Σq⁻¹ Δ - k + ln(det Σq / det Σp)].
double HandKl(const float* mp, const float* lp, const float* mq, const float* lq, int64_t dim) {
  double trace = 0, quad = 0, log_det_q = 0, log_det_p = 0;
  for (int64_t j = 0; j < dim; ++j) {
    const double sp = std::exp(double(lp[j])), sq = std::exp(double(lq[j]));
    trace += (sp * sp) / (sq * sq);
    quad += (double(mq[j]) - mp[j]) * (double(mq[j]) - mp[j]) / (sq * sq);
    log_det_q += std::log(sq * sq);
    log_det_p += std::log(sp * sp);
  }
  return 0.5 * (trace + quad - dim + log_det_q - log_det_p);
}

// Log-stds within about +-0.6, so that std ratios stay below ~3 and central differences of the
// float KL are accurate (its curvature grows like var_p / var_q).
struct Pair {
  RowMatrix mp, lp, mq, lq;
  Pair(int64_t lp_rows, int64_t lq_rows, uint64_t seed) {
    Rng rng(seed);
    mp = RandomMatrix(kRows, kDim, rng);
    lp = RandomMatrix(lp_rows, kDim, rng, 0.3);
    mq = RandomMatrix(kRows, kDim, rng);
    lq = RandomMatrix(lq_rows, kDim, rng, 0.3);
  }
  DiagGaussian p() const { return {View(mp), View(lp)}; }
  DiagGaussian q() const { return {View(mq), View(lq)}; }
  const float* Lp(int64_t r) const { return lp.data() + (r / (kRows / lp.rows())) * kDim; }
  const float* Lq(int64_t r) const { return lq.data() + (r / (kRows / lq.rows())) * kDim; }
};

// (p's log-std rows, q's log-std rows): per row / shared, per task / per task, shared / per row.
class KlBroadcastTest : public ::testing::TestWithParam<std::pair<int64_t, int64_t>> {};

TEST_P(KlBroadcastTest, MatchesHandComputation) {
  const auto [lp_rows, lq_rows] = GetParam();
  Pair f(lp_rows, lq_rows, 61);
  RowMatrix kl(kRows, 1);
  GaussianKl(f.p(), f.q(), View(kl));
  for (int64_t r = 0; r < kRows; ++r)
    EXPECT_NEAR(kl(r, 0), HandKl(&f.mp(r, 0), f.Lp(r), &f.mq(r, 0), f.Lq(r), kDim), 2e-5) << r;
}

TEST_P(KlBroadcastTest, BackwardMatchesFiniteDifferences) {
  const auto [lp_rows, lq_rows] = GetParam();
  Pair f(lp_rows, lq_rows, 62);
  Rng rng(63);
  RowMatrix c = RandomMatrix(kRows, 1, rng), kl(kRows, 1);
  auto loss = [&] {
    GaussianKl(f.p(), f.q(), View(kl));
    return testing::Dot(View(kl), c);
  };
  RowMatrix dmp = RowMatrix::Zero(kRows, kDim), dmq = RowMatrix::Zero(kRows, kDim);
  RowMatrix dlp = RowMatrix::Zero(lp_rows, kDim), dlq = RowMatrix::Zero(lq_rows, kDim);
  GaussianKlBackward(f.p(), f.q(), View(c), {View(dmp), View(dlp)}, {View(dmq), View(dlq)});
  auto span = [](RowMatrix& m) { return std::span<float>(m.data(), m.size()); };
  testing::ExpectGradient(span(f.mp), span(dmp), loss, {}, "d_p.mean");
  testing::ExpectGradient(span(f.lp), span(dlp), loss, {}, "d_p.log_std");
  testing::ExpectGradient(span(f.mq), span(dmq), loss, {}, "d_q.mean");
  testing::ExpectGradient(span(f.lq), span(dlq), loss, {}, "d_q.log_std");
}

INSTANTIATE_TEST_SUITE_P(Broadcasts, KlBroadcastTest,
                         ::testing::Values(std::pair<int64_t, int64_t>{kRows, 1},
                                           std::pair<int64_t, int64_t>{3, 3},
                                           std::pair<int64_t, int64_t>{1, kRows}));

// E_p[log p(x) - log q(x)] over 200 000 samples of p, within 4 standard errors.
TEST(GaussianKl, MatchesMonteCarlo) {
  const int64_t n = 200000, dim = 2;
  RowMatrix mp(n, dim), mq(n, dim), lp(1, dim), lq(1, dim);
  for (int64_t r = 0; r < n; ++r) {
    mp.row(r) << 0.2f, -0.5f;
    mq.row(r) << -0.3f, 0.4f;
  }
  lp << -0.2f, 0.3f;
  lq << 0.1f, -0.1f;
  const DiagGaussian p{View(mp), View(lp)}, q{View(mq), View(lq)};
  RowMatrix eps(n, dim), x(n, dim), log_p(n, 1), log_q(n, 1), kl(n, 1);
  Rng stream(64);
  SampleStandardNormal({&stream, 1}, View(eps));
  GaussianSample(p, View(eps), View(x));
  GaussianLogProb(p, View(x), View(log_p));
  GaussianLogProb(q, View(x), View(log_q));
  double sum = 0, sq = 0;
  for (int64_t i = 0; i < n; ++i) {
    const double v = double(log_p(i, 0)) - log_q(i, 0);
    sum += v;
    sq += v * v;
  }
  const double mc = sum / n, se = std::sqrt((sq / n - mc * mc) / n);
  GaussianKl(p, q, View(kl));
  EXPECT_NEAR(kl(0, 0), mc, 4 * se);
  EXPECT_GT(kl(0, 0), 0.1f);
}

TEST(GaussianKl, ToStandardEqualsKlToZeroMeanUnitStd) {
  Pair f(kRows, 1, 65);
  RowMatrix zeros_m = RowMatrix::Zero(kRows, kDim), zeros_l = RowMatrix::Zero(1, kDim);
  RowMatrix a(kRows, 1), b(kRows, 1), self(kRows, 1);
  GaussianKlToStandard(f.p(), View(a));
  GaussianKl(f.p(), {View(zeros_m), View(zeros_l)}, View(b));
  GaussianKl(f.p(), f.p(), View(self));
  for (int64_t r = 0; r < kRows; ++r) {
    EXPECT_NEAR(a(r, 0), b(r, 0), 1e-6);
    EXPECT_NEAR(a(r, 0), HandKl(&f.mp(r, 0), f.Lp(r), &zeros_m(r, 0), &zeros_l(0, 0), kDim), 2e-5);
    EXPECT_EQ(self(r, 0), 0.0f);
  }
}

TEST(GaussianKl, ToStandardBackwardMatchesFiniteDifferences) {
  for (int64_t ls_rows : {kRows, int64_t{1}}) {
    Pair f(ls_rows, 1, 66);
    Rng rng(67);
    RowMatrix c = RandomMatrix(kRows, 1, rng), kl(kRows, 1);
    auto loss = [&] {
      GaussianKlToStandard(f.p(), View(kl));
      return testing::Dot(View(kl), c);
    };
    RowMatrix dm = RowMatrix::Zero(kRows, kDim), dl = RowMatrix::Zero(ls_rows, kDim);
    GaussianKlToStandardBackward(f.p(), View(c), {View(dm), View(dl)});
    testing::ExpectGradient({f.mp.data(), size_t(f.mp.size())}, {dm.data(), size_t(dm.size())},
                            loss, {}, "d_mean");
    testing::ExpectGradient({f.lp.data(), size_t(f.lp.size())}, {dl.data(), size_t(dl.size())},
                            loss, {}, "d_log_std");
  }
}

TEST(GaussianKl, RejectsLogStdRowsThatDoNotNest) {
  Pair f(2, 3, 68);  // 2 and 3 both divide 6 but not each other
  RowMatrix kl(kRows, 1);
  EXPECT_THROW(GaussianKl(f.p(), f.q(), View(kl)), Error);
}

}  // namespace
}  // namespace apb::nn
