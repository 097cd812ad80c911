#include "nn/tanh_gaussian.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "nn/mlp.h"
#include "nn/twin_critic.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

std::vector<Rng> Streams(int64_t n, uint64_t seed) {
  std::vector<Rng> s;
  for (int64_t i = 0; i < n; ++i) s.emplace_back(seed, i);
  return s;
}

// log N(u; m, s) - log(1 - tanh(u)^2) with u = m + s eps, in double, by hand.
double HandLogProb(double m, double log_s, double eps) {
  const double s = std::exp(log_s), u = m + s * eps;
  const double log_normal = -0.5 * eps * eps - std::log(s * std::sqrt(2 * std::numbers::pi));
  return log_normal - std::log(1 - std::tanh(u) * std::tanh(u));
}

TEST(TanhGaussian, SampleMatchesHandComputation) {
  const int64_t rows = 5, d = 3;
  TanhGaussian head(d);
  Rng rng(91);
  RowMatrix out = RandomMatrix(rows, 2 * d, rng, 0.7);
  TanhGaussianCache cache = head.MakeCache(rows + 3);
  std::vector<Rng> streams = Streams(rows, 92);
  head.Sample(View(out), streams, cache);
  for (int64_t r = 0; r < rows; ++r) {
    double want = 0;
    for (int64_t j = 0; j < d; ++j) {
      const double m = out(r, j), l = out(r, d + j), e = cache.eps(r, j);
      want += HandLogProb(m, l, e);
      EXPECT_NEAR(head.Action(cache, rows).Row(r)[j], std::tanh(m + std::exp(l) * e), 1e-6);
    }
    EXPECT_NEAR(head.LogProb(cache, rows).data[r], want, 2e-5 * (1 + std::abs(want))) << r;
  }
  // the noise is the streams' (one per row)
  Rng ref(92, 2);
  EXPECT_EQ(cache.eps(2, 0), static_cast<float>(ref.Normal()));
}

// Where tanh saturates (|u| = 15: 1 - tanh^2 is 0 in float and 3.7e-13 in double) the stable
// correction stays exact: log(1 - tanh(u)^2) = log 4 - 2|u| - 2 log1p(e^{-2|u|}).
TEST(TanhGaussian, SaturatedModeHasAFiniteExactLogProb) {
  TanhGaussian head(2);
  RowMatrix out(1, 4);
  out << 15.0f, -15.0f, -1.0f, 0.5f;
  TanhGaussianCache cache = head.MakeCache(1);
  head.Mode(View(out), cache);
  double want = 0;
  for (int j = 0; j < 2; ++j) {
    const double u = out(0, j), l = out(0, 2 + j);
    const double log_det =
        std::log(4.0) - 2 * std::abs(u) - 2 * std::log1p(std::exp(-2 * std::abs(u)));
    want += -l - 0.5 * std::log(2 * std::numbers::pi) - log_det;
  }
  EXPECT_NEAR(cache.log_prob(0, 0), want, 1e-5 * std::abs(want));
  EXPECT_EQ(cache.action(0, 0), 1.0f);
  EXPECT_EQ(cache.eps(0, 1), 0.0f);
}

// Gradient of d_log_prob . log pi + d_action . a + regulariser w.r.t. the network output, eps
// held fixed, with some log-stds clamped (their gradient must be 0).
TEST(TanhGaussian, BackwardMatchesFiniteDifferences) {
  const int64_t rows = 6, d = 3;
  const LogStdBounds bounds{-2.0f, 0.5f};
  TanhGaussian head(d, bounds);
  Rng rng(93);
  RowMatrix out = RandomMatrix(rows, 2 * d, rng, 0.6);
  out(1, d) = 0.9f;       // above max
  out(4, d + 2) = -3.0f;  // below min
  RowMatrix d_action = RandomMatrix(rows, d, rng), d_log_prob = RandomMatrix(rows, 1, rng);
  const TanhGaussianRegularizer reg{0.3f, 0.2f};
  TanhGaussianCache cache = head.MakeCache(rows);
  auto loss = [&] {
    std::vector<Rng> streams = Streams(2, 94);  // per task: 2 tasks of 3 rows
    head.Sample(View(out), streams, cache);
    double l = testing::Dot(head.LogProb(cache, rows), d_log_prob) +
               testing::Dot(head.Action(cache, rows), d_action);
    for (int64_t i = 0; i < rows * d; ++i) {
      l += reg.mean_l2 * double(cache.mean.data()[i]) * cache.mean.data()[i];
      l += reg.log_std_l2 * double(cache.log_std.data()[i]) * cache.log_std.data()[i];
    }
    return l;
  };
  loss();
  RowMatrix d_out(rows, 2 * d);
  head.Backward(View(out), View(d_action), View(d_log_prob), reg, cache, View(d_out));
  EXPECT_EQ(d_out(1, d), 0.0f);
  EXPECT_EQ(d_out(4, d + 2), 0.0f);
  testing::ExpectGradient({out.data(), size_t(out.size())}, {d_out.data(), size_t(d_out.size())},
                          loss, {}, "d_out");
  // null d_action: only the log-prob term
  RowMatrix d_only(rows, 2 * d);
  head.Backward(View(out), ConstMatrixView{}, View(d_log_prob), {}, cache, View(d_only));
  RowMatrix zero_da = RowMatrix::Zero(rows, d), d_ref(rows, 2 * d);
  head.Backward(View(out), View(zero_da), View(d_log_prob), {}, cache, View(d_ref));
  EXPECT_TRUE(d_only == d_ref);
}

// SAC's actor step end to end: loss = mean_r [alpha log pi(a_r|s_r) - Q1(s_r, a_r)] with a
// through the actor network, the head and the critic's action gradient; actor-parameter
// gradient against finite differences.
TEST(TanhGaussian, SacActorLossGradientThroughTheNetworks) {
  const int64_t rows = 8, ds = 4, da = 2;
  const float alpha = 0.2f;
  ParamSet actor_params;
  Mlp actor(actor_params, "pi", 1, {ds, 16, 2 * da}, Activation::kRelu, Activation::kNone,
            actor_params.AddGroup("actor"));
  actor_params.Allocate();
  TwinCriticConfig qc;
  qc.obs_dim = ds;
  qc.act_dim = da;
  qc.hidden = {16};
  qc.activation = Activation::kTanh;
  TwinCritic critic(qc);
  Rng rng(95);
  actor.InitFanInUniform(0, rng);
  critic.InitFanInUniform(0, rng);
  TanhGaussian head(da);
  RowMatrix obs = RandomMatrix(rows, ds, rng);
  MlpCache pi_cache = actor.MakeCache(rows);
  TanhGaussianCache head_cache = head.MakeCache(rows);
  TwinCriticCache q_cache = critic.MakeCache(rows);
  auto loss = [&] {
    std::vector<Rng> streams = Streams(rows, 96);
    actor.Forward(View(obs), rows, pi_cache);
    head.Sample(actor.Output(pi_cache, rows), streams, head_cache);
    critic.Forward(View(obs), head.Action(head_cache, rows), rows, Heads::kQ1, q_cache);
    double l = 0;
    for (int64_t r = 0; r < rows; ++r)
      l += (alpha * double(head_cache.log_prob(r, 0)) - critic.Q(q_cache, 0, rows).data[r]) / rows;
    return l;
  };
  loss();
  RowMatrix d_q = RowMatrix::Constant(rows, 1, -1.0f / rows);
  RowMatrix d_logp = RowMatrix::Constant(rows, 1, alpha / rows), d_act(rows, da),
            d_out(rows, 2 * da);
  MatrixView d_act_view = View(d_act);
  critic.Backward(View(d_q), ConstMatrixView{}, rows, false, q_cache, &d_act_view);
  head.Backward(actor.Output(pi_cache, rows), View(d_act), View(d_logp), {}, head_cache,
                View(d_out));
  actor.Backward(View(obs), View(d_out), rows, pi_cache, 1.0f, true, nullptr);
  for (float g : critic.params().grads()) ASSERT_EQ(g, 0.0f);
  testing::ExpectGradient(actor_params.values(), actor_params.grads(), loss, {}, "actor");
}

TEST(TanhGaussian, BitIdenticalOnOneAndTwoThreads) {
  const int64_t rows = 2000, d = 6;
  std::vector<float> result[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    TanhGaussian head(d);
    Rng rng(97);
    RowMatrix out = RandomMatrix(rows, 2 * d, rng), d_a = RandomMatrix(rows, d, rng);
    RowMatrix d_lp = RandomMatrix(rows, 1, rng), d_out(rows, 2 * d);
    TanhGaussianCache cache = head.MakeCache(rows);
    std::vector<Rng> streams = Streams(10, 98);  // 10 tasks of 200 rows
    head.Sample(View(out), streams, cache);
    head.Backward(View(out), View(d_a), View(d_lp), {}, cache, View(d_out));
    auto& r = result[threads - 1];
    r.assign(cache.action.data(), cache.action.data() + rows * d);
    r.insert(r.end(), cache.log_prob.data(), cache.log_prob.data() + rows);
    r.insert(r.end(), d_out.data(), d_out.data() + d_out.size());
  }
  EXPECT_TRUE(testing::BitEqual(result[0], result[1]));
}

TEST(TanhGaussian, RejectsBadInput) {
  EXPECT_THROW(TanhGaussian(0), Error);
  EXPECT_THROW(TanhGaussian(2, LogStdBounds{2.0f, -20.0f}), Error);
  TanhGaussian head(2);
  TanhGaussianCache cache = head.MakeCache(2);
  RowMatrix wide(2, 5), many(3, 4);
  EXPECT_THROW(head.Mode(View(wide), cache), Error);
  EXPECT_THROW(head.Mode(View(many), cache), Error);
}

}  // namespace
}  // namespace apb::nn
