#include "nn/adam.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "common/error.h"

namespace apb::nn {
namespace {

struct Fixture {
  ParamSet p;
  int a = p.AddGroup("a"), b = p.AddGroup("b");
  int wa = p.AddTensor("wa", {3}, a), wb = p.AddTensor("wb", {2}, b);
  Fixture() { p.Allocate(); }
};

TEST(Adam, TwoStepsMatchHandComputation) {
  Fixture f;
  AdamConfig cfg;
  cfg.learning_rate = 0.1f;
  Adam adam(f.p, cfg);
  adam.SetLearningRate(f.b, 0.01f);
  const float p0[3] = {1.0f, -2.0f, 0.5f}, g1[3] = {0.3f, -0.1f, 2.0f}, g2[3] = {-0.2f, 0.4f, 1.0f};
  for (int i = 0; i < 3; ++i) f.p.Value(f.wa)[i] = p0[i];
  f.p.Value(f.wb)[0] = 1.0f;
  for (int i = 0; i < 3; ++i) f.p.Grad(f.wa)[i] = g1[i];
  f.p.Grad(f.wb)[0] = 0.5f;
  adam.Step(f.p);
  f.p.ZeroGrad();
  for (int i = 0; i < 3; ++i) f.p.Grad(f.wa)[i] = g2[i];
  adam.Step(f.p);
  for (int i = 0; i < 3; ++i) {
    // by hand, in double
    double m = 0.1 * g1[i], v = 0.001 * g1[i] * g1[i], p = p0[i];
    p -= 0.1 * (m / 0.1) / (std::sqrt(v / 0.001) + 1e-8);
    m = 0.9 * m + 0.1 * g2[i];
    v = 0.999 * v + 0.001 * g2[i] * g2[i];
    p -= 0.1 * (m / (1 - 0.81)) / (std::sqrt(v / (1 - 0.999 * 0.999)) + 1e-8);
    EXPECT_NEAR(f.p.Value(f.wa)[i], p, 1e-6) << i;
  }
  // group b at lr 0.01: first step moves by lr * sign(g), second has g = 0
  const double m1 = 0.05, v1 = 0.00025;
  const double m2 = 0.9 * m1, v2 = 0.999 * v1;
  const double expect = 1.0 - 0.01 - 0.01 * (m2 / 0.19) / (std::sqrt(v2 / (1 - 0.998001)) + 1e-8);
  EXPECT_NEAR(f.p.Value(f.wb)[0], expect, 1e-6);
  EXPECT_EQ(adam.step(f.a), 2);
}

TEST(Adam, FrozenGroupIsUntouchedAndResetClearsMoments) {
  Fixture f;
  Adam adam(f.p);
  f.p.SetFrozen(f.b, true);
  f.p.Value(f.wb)[0] = 3.0f;
  for (int s = 0; s < 10; ++s) {
    for (float& g : f.p.grads()) g = 1.0f;
    adam.Step(f.p);
  }
  EXPECT_EQ(f.p.Value(f.wb)[0], 3.0f);
  EXPECT_EQ(adam.step(f.b), 0);
  EXPECT_EQ(adam.step(f.a), 10);
  EXPECT_NE(adam.m()[f.p.tensors()[f.wa].offset], 0.0f);
  adam.ResetGroup(f.a);
  EXPECT_EQ(adam.step(f.a), 0);
  for (float m : adam.m()) EXPECT_EQ(m, 0.0f);
  for (float v : adam.v()) EXPECT_EQ(v, 0.0f);
}

TEST(Adam, RejectsBadConfig) {
  Fixture f;
  AdamConfig cfg;
  cfg.beta1 = 1.0f;
  EXPECT_THROW({ Adam adam(f.p, cfg); }, Error);
}

TEST(AdamW, RejectsNegativeDecay) {
  Fixture f;
  AdamConfig decay;
  decay.weight_decay = -1e-4f;
  EXPECT_THROW({ Adam adam(f.p, decay); }, Error);
  Adam adam(f.p);
  EXPECT_THROW(adam.SetWeightDecay(f.a, -1.0f), Error);
}

// AdamW (torch.optim.AdamW): p *= 1 - lr * decay, then the Adam step; group b keeps decay 0.
TEST(AdamW, TwoStepsMatchHandComputation) {
  Fixture f;
  AdamConfig cfg;
  cfg.learning_rate = 0.1f;
  cfg.weight_decay = 0.5f;
  Adam adam(f.p, cfg);
  adam.SetWeightDecay(f.b, 0.0f);
  const float p0[3] = {1.0f, -2.0f, 0.5f}, g1[3] = {0.3f, -0.1f, 2.0f}, g2[3] = {-0.2f, 0.4f, 1.0f};
  for (int i = 0; i < 3; ++i) f.p.Value(f.wa)[i] = p0[i];
  f.p.Value(f.wb)[0] = 1.0f;
  for (int i = 0; i < 3; ++i) f.p.Grad(f.wa)[i] = g1[i];
  f.p.Grad(f.wb)[0] = 0.5f;
  adam.Step(f.p);
  for (int i = 0; i < 3; ++i) f.p.Grad(f.wa)[i] = g2[i];
  f.p.Grad(f.wb)[0] = 0.0f;
  adam.Step(f.p);
  for (int i = 0; i < 3; ++i) {
    double m = 0.1 * g1[i], v = 0.001 * g1[i] * g1[i], p = p0[i];
    p *= 1 - 0.1 * 0.5;
    p -= 0.1 * (m / 0.1) / (std::sqrt(v / 0.001) + 1e-8);
    m = 0.9 * m + 0.1 * g2[i];
    v = 0.999 * v + 0.001 * g2[i] * g2[i];
    p *= 1 - 0.1 * 0.5;
    p -= 0.1 * (m / (1 - 0.81)) / (std::sqrt(v / (1 - 0.999 * 0.999)) + 1e-8);
    EXPECT_NEAR(f.p.Value(f.wa)[i], p, 1e-6) << i;
  }
  // decay 0: the plain Adam update of group b, as in TwoStepsMatchHandComputation
  const double m1 = 0.05, v1 = 0.00025, m2 = 0.9 * m1, v2 = 0.999 * v1;
  const double expect = 1.0 - 0.1 - 0.1 * (m2 / 0.19) / (std::sqrt(v2 / (1 - 0.998001)) + 1e-8);
  EXPECT_NEAR(f.p.Value(f.wb)[0], expect, 1e-6);
  EXPECT_FLOAT_EQ(adam.weight_decay(f.a), 0.5f);
  EXPECT_EQ(adam.weight_decay(f.b), 0.0f);
}

// With a zero gradient and zero moments, only the decay acts: p *= (1 - lr * decay) each step.
TEST(AdamW, ZeroGradientDecaysGeometrically) {
  Fixture f;
  AdamConfig cfg;
  cfg.learning_rate = 0.01f;
  cfg.weight_decay = 0.1f;
  Adam adam(f.p, cfg);
  f.p.Value(f.wa)[0] = 2.0f;
  float want = 2.0f;
  const float factor = static_cast<float>(1.0 - 0.01 * double(0.1f));
  for (int s = 0; s < 5; ++s) {
    adam.Step(f.p);
    want *= factor;
  }
  EXPECT_EQ(f.p.Value(f.wa)[0], want);
}

// Decay 0 is plain Adam bit for bit, and a frozen group is untouched by the decay too.
TEST(AdamW, ZeroDecayIsAdamBitForBitAndFrozenGroupsDoNotDecay) {
  Fixture x, y;
  AdamConfig cfg;
  cfg.learning_rate = 0.05f;
  Adam plain(x.p, cfg);
  cfg.weight_decay = 0.0f;
  Adam zero(y.p, cfg);
  for (int s = 0; s < 4; ++s) {
    for (size_t i = 0; i < x.p.grads().size(); ++i) {
      x.p.grads()[i] = y.p.grads()[i] = 0.1f * float(i + 1) * (s % 2 ? -1.0f : 1.0f);
    }
    plain.Step(x.p);
    zero.Step(y.p);
  }
  EXPECT_EQ(0, std::memcmp(x.p.values().data(), y.p.values().data(), x.p.values().size_bytes()));
  Fixture f;
  cfg.weight_decay = 0.5f;
  Adam adamw(f.p, cfg);
  f.p.SetFrozen(f.b, true);
  f.p.Value(f.wb)[0] = 3.0f;
  adamw.Step(f.p);
  EXPECT_EQ(f.p.Value(f.wb)[0], 3.0f);
}

// A group shared out to three tasks, each with its own step count: a task reset mid-run
// then steps exactly like a fresh one-task optimiser, and the other tasks do not notice.
TEST(Adam, PerTaskStepCountsMakeAResetTaskAFreshOptimiser) {
  auto make = [](ParamSet& p, int tasks) {
    const int g = p.AddGroup("adapters");
    p.AddTensor("w", {tasks, 2}, g);
    p.AddTensor("b", {tasks}, g);
    p.Allocate();
    return g;
  };
  ParamSet three;
  const int g = make(three, 3);
  Adam adam(three, AdamConfig{0.05f});
  // task k owns w[k, 0:2] and b[k]
  std::vector<std::vector<Adam::Range>> ranges;
  for (int64_t k = 0; k < 3; ++k) ranges.push_back({{2 * k, 2 * k + 2}, {6 + k, 6 + k + 1}});
  adam.SetTaskRanges(g, ranges);
  ParamSet one;
  make(one, 1);
  Adam fresh(one, AdamConfig{0.05f});
  ParamSet untouched;  // three tasks, never reset
  make(untouched, 3);
  Adam plain(untouched, AdamConfig{0.05f});
  plain.SetTaskRanges(g, ranges);
  auto grads = [](ParamSet& p, int step) {
    for (size_t i = 0; i < p.grads().size(); ++i)
      p.grads()[i] = std::sin(1.3f * static_cast<float>(i) + 0.7f * static_cast<float>(step));
  };
  for (int s = 0; s < 5; ++s) {
    grads(three, s);
    grads(untouched, s);
    adam.Step(three);
    plain.Step(untouched);
  }
  adam.ResetTask(g, 1);
  std::fill(three.values().begin(), three.values().end(), 0.0f);
  std::fill(untouched.values().begin(), untouched.values().end(), 0.0f);
  EXPECT_EQ(adam.task_steps(g)[1], 0);
  EXPECT_EQ(adam.task_steps(g)[0], 5);
  for (int s = 0; s < 4; ++s) {
    grads(three, s);
    grads(untouched, s);
    one.grads()[0] = three.grads()[2];
    one.grads()[1] = three.grads()[3];
    one.grads()[2] = three.grads()[7];
    adam.Step(three);
    plain.Step(untouched);
    fresh.Step(one);
  }
  EXPECT_EQ(three.values()[2], one.values()[0]);  // task 1 == a fresh optimiser
  EXPECT_EQ(three.values()[3], one.values()[1]);
  EXPECT_EQ(three.values()[7], one.values()[2]);
  for (int i : {0, 1, 4, 5, 6, 8}) EXPECT_EQ(three.values()[i], untouched.values()[i]) << i;
  EXPECT_THROW(adam.SetTaskRanges(g, {{{0, 3}}, {{2, 4}}}), Error);  // overlap
}

}  // namespace
}  // namespace apb::nn
