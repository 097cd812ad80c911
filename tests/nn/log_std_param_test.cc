#include "nn/log_std_param.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "nn/diag_gaussian.h"
#include "nn/mlp.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

TEST(LogStdParam, OwnGroupInitAndViews) {
  ParamSet p;
  const int body = p.AddGroup("body");
  p.AddTensor("w", {5}, body);
  LogStdParam log_std(p, "log_std", 3, 2);
  p.Allocate();
  EXPECT_EQ(p.groups()[log_std.group()].name, "log_std");
  EXPECT_EQ(p.tensors()[log_std.tensor()].shape, (std::vector<int64_t>{3, 2}));
  log_std.Init(0.5f);
  ConstMatrixView v = log_std.Values();
  EXPECT_EQ(v.rows, 3);
  EXPECT_EQ(v.cols, 2);
  for (int64_t i = 0; i < 6; ++i) EXPECT_FLOAT_EQ(v.data[i], std::log(0.5f));
  // the same place inside a slab-shaped vector
  std::vector<float> theta(p.values().begin(), p.values().end());
  theta[p.tensors()[log_std.tensor()].offset + 4] = 7.0f;
  EXPECT_EQ(log_std.Values(theta).Row(2)[0], 7.0f);
  std::vector<float> grads(p.size());
  log_std.Grads(grads).Row(1)[1] = 3.0f;
  EXPECT_EQ(grads[p.tensors()[log_std.tensor()].offset + 3], 3.0f);
  EXPECT_EQ(log_std.Grads().data, p.Grad(log_std.tensor()));
  // frozen: null gradient views, so the Gaussian backward does no work for it
  p.SetFrozen(log_std.group(), true);
  EXPECT_EQ(log_std.Grads().data, nullptr);
  EXPECT_EQ(log_std.Grads(grads).data, nullptr);
  std::vector<float> short_theta(p.size() - 1);
  EXPECT_THROW(log_std.Values(short_theta), Error);
  EXPECT_THROW(log_std.Init(0.0f), Error);
}

// MAML's policy: mean = Mlp(s), a state-independent log-std per task; the gradient of the
// REINFORCE loss sum_r A_r log pi(a_r | s_r) w.r.t. every parameter, against finite
// differences, at the stored weights and at a θ' held outside the ParamSet.
TEST(LogStdParam, GaussianPolicyGradientMatchesFiniteDifferences) {
  for (int tasks : {1, 3}) {
    const int64_t rpt = 4, rows = tasks * rpt, ds = 4, da = 2;
    ParamSet p;
    Mlp mean(p, "mean", 1, {ds, 8, da}, Activation::kTanh, Activation::kNone, p.AddGroup("body"));
    LogStdParam log_std(p, "log_std", tasks, da);
    p.Allocate();
    Rng rng(71);
    mean.InitFanInUniform(0, rng);
    log_std.Init(0.8f);
    for (int64_t i = 0; i < tasks * da; ++i) log_std.MutableValues().data[i] += 0.1f * float(i);
    RowMatrix s = RandomMatrix(rows, ds, rng), a = RandomMatrix(rows, da, rng);
    RowMatrix adv = RandomMatrix(rows, 1, rng), logp(rows, 1), d_mean(rows, da);
    MlpCache cache = mean.MakeCache(rows);
    // at θ given as a flat vector (the stored one, or θ')
    auto loss_at = [&](std::span<const float> theta) {
      mean.Forward(theta, View(s), rows, cache);
      GaussianLogProb({mean.Output(cache, rows), log_std.Values(theta)}, View(a), View(logp));
      return testing::Dot(View(logp), adv);
    };
    auto grad_at = [&](std::span<const float> theta, std::span<float> grads) {
      loss_at(theta);
      d_mean.setZero();
      GaussianLogProbBackward({mean.Output(cache, rows), log_std.Values(theta)}, View(a), View(adv),
                              {View(d_mean), log_std.Grads(grads)}, MatrixView{});
      mean.Backward(theta, grads, View(s), View(d_mean), rows, cache, 1.0f, true, nullptr);
    };
    grad_at(p.values(), p.grads());
    testing::ExpectGradient(
        p.values(), p.grads(), [&] { return loss_at(p.values()); }, {}, "stored θ");
    std::vector<float> theta(p.values().begin(), p.values().end()), grads(p.size(), 0.0f);
    for (float& v : theta) v += static_cast<float>(0.1 * rng.Normal());
    grad_at(theta, grads);
    testing::ExpectGradient(
        theta, grads, [&] { return loss_at(theta); }, {}, "θ'");
  }
}

}  // namespace
}  // namespace apb::nn
