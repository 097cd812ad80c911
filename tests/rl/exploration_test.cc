// Parameter noise and the periodic adapter reset: exactly the chosen group of the chosen task
// changes, the learning copy never does, and the adaptive rule moves σ the right way.
#include <cmath>

#include <gtest/gtest.h>

#include "common/expect_error.h"

#include "rl/adapter_reset.h"
#include "rl/param_noise.h"
#include "rl/task_slices.h"
#include "rl/algos/td3_learner.h"
#include "td3_run.h"

namespace apb::rl {
namespace {

nn::ApbPolicyConfig Config(int tasks) {
  nn::ApbPolicyConfig c;
  c.num_tasks = tasks;
  c.obs_dim = 17;
  c.act_dim = 6;
  c.hidden = {32, 32};
  return c;
}

void Init(nn::ApbPolicy& p, uint64_t seed) {
  Rng rng(seed);
  p.InitBackboneFanIn(rng);
  for (int k = 0; k < p.config().num_tasks; ++k) p.InitAdaptersFanIn(k, rng);
}

std::vector<float> Values(const nn::ApbPolicy& p) {
  return {p.params().values().begin(), p.params().values().end()};
}

// Whether slab position i belongs to task k's adapters.
bool InTaskAdapters(const nn::ApbPolicy& p, int k, int64_t i) {
  for (const SliceRange& s : TaskSlices(p.params(), p.adapter_group(), p.config().num_tasks, k))
    if (i >= s.offset && i < s.offset + s.size) return true;
  return false;
}

TEST(ParamNoiseTest, PerturbsOnlyTheTasksAdaptersOfTheActingCopy) {
  nn::ApbPolicy learning(Config(3)), acting(Config(3));
  Init(learning, 1);
  Init(acting, 1);
  const std::vector<float> before = Values(learning);
  ParamNoiseConfig cfg;
  cfg.sigma = 0.05;
  ParamNoise noise(cfg, learning);
  Rng rng(2);
  noise.Perturb(1, learning, rng, &acting);
  EXPECT_EQ(Values(learning), before);  // the learning copy is untouched
  const std::vector<float> after = Values(acting);
  double sq = 0;
  int64_t n = 0;
  for (size_t i = 0; i < after.size(); ++i) {
    if (InTaskAdapters(learning, 1, i)) {
      sq += (after[i] - before[i]) * (after[i] - before[i]);
      ++n;
    } else {
      ASSERT_EQ(after[i], before[i]) << i;  // backbone and other tasks unchanged
    }
  }
  ASSERT_EQ(n, 17 * 17 + 17 + 6 * 6 + 6);
  EXPECT_NEAR(std::sqrt(sq / n), 0.05, 0.006);
}

TEST(ParamNoiseTest, AdaptiveRuleShrinksAboveAndGrowsBelowTheTarget) {
  nn::ApbPolicy policy(Config(2));
  ParamNoiseConfig cfg;
  cfg.sigma = 0.1;
  cfg.target_distance = 0.2;
  ParamNoise noise(cfg, policy);
  nn::RowMatrix clean = nn::RowMatrix::Zero(4, 6), noisy = nn::RowMatrix::Zero(4, 6);
  noisy.topRows(2).setConstant(0.5f);     // task 0: RMS distance 0.5 > 0.2
  noisy.bottomRows(2).setConstant(0.1f);  // task 1: 0.1 < 0.2
  noise.Adapt(nn::View(clean), nn::View(noisy), 2);
  EXPECT_DOUBLE_EQ(noise.sigma(0), 0.1 / 1.01);
  EXPECT_DOUBLE_EQ(noise.sigma(1), 0.1 * 1.01);
}

TEST(ParamNoiseTest, RejectsASharedGroupAndBadConfig) {
  nn::ApbPolicy policy(Config(2));  // shared backbone
  ParamNoiseConfig cfg;
  cfg.group = "backbone";
  EXPECT_THROW(ParamNoise(cfg, policy), Error);
  cfg.group = "critic";
  EXPECT_THROW(ParamNoise(cfg, policy), Error);
  cfg.group = "adapters";
  cfg.sigma = -1;
  EXPECT_THROW(ParamNoise(cfg, policy), Error);
}

TEST(AdapterResetTest, ReinitialisesExactlyTheChosenTasksAdaptersAndMoments) {
  nn::ApbPolicy policy(Config(3));
  Init(policy, 3);
  nn::Adam adam(policy.params());
  UsePerTaskAdamSteps(policy.params(), 3, &adam);
  for (float& g : policy.params().grads()) g = 0.5f;
  adam.Step(policy.params());  // non-zero moments everywhere
  const std::vector<float> before = Values(policy);
  const std::vector<float> m_before(adam.m().begin(), adam.m().end());
  ResetConfig cfg;
  cfg.every_episodes = 1;
  cfg.init_scale = 0.01;
  Rng rng(4);
  ResetTaskGroup(cfg, 2, rng, &policy, &adam);
  const std::vector<float> after = Values(policy);
  double sq = 0;
  int64_t changed = 0;
  for (size_t i = 0; i < after.size(); ++i) {
    if (InTaskAdapters(policy, 2, i)) {
      EXPECT_EQ(adam.m()[i], 0.0f);
      EXPECT_EQ(adam.v()[i], 0.0f);
      sq += after[i] * after[i];
      changed += after[i] != before[i];
    } else {
      ASSERT_EQ(after[i], before[i]) << i;
      ASSERT_EQ(adam.m()[i], m_before[i]) << i;
    }
  }
  EXPECT_GT(changed, 17 * 17);  // weights redrawn (biases are set to 0)
  EXPECT_NEAR(std::sqrt(sq / (17 * 17 + 17 + 36 + 6)), 0.01, 0.002);
  EXPECT_EQ(policy.h().Bias(2)[0], 0.0f);
  EXPECT_EQ(adam.task_steps(policy.adapter_group())[2], 0);  // task 2 alone restarts
  EXPECT_EQ(adam.task_steps(policy.adapter_group())[1], 1);
  nn::Adam shared(policy.params());  // no per-task counts: a reset is refused
  testing::ExpectErrorMentions([&] { ResetTaskGroup(cfg, 1, rng, &policy, &shared); },
                               "no per-task Adam step counts");
}

TEST(AdapterResetTest, TrainingWithParamNoiseAndResetsIsDeterministic) {
  auto run = [](int threads) {
    Td3RunConfig r;
    r.loop.family = "point-reach";
    r.loop.params = {0.5, 2.0};
    r.loop.steps = 700;
    r.loop.start_steps = 200;
    r.loop.eval_every = 350;
    r.loop.eval_episodes = 2;
    r.loop.buffer_size = 2000;
    r.loop.seed = 5;
    r.loop.num_threads = threads;
    r.learner.explore = "param";
    r.learner.param_noise.sigma = 0.05;
    r.learner.param_noise.adaptive = true;
    r.learner.param_noise.adapt_every = 20;
    r.learner.reset.every_episodes = 3;
    r.learner.td3.hidden = {32, 32};
    r.learner.td3.batch_size = 32;
    const Td3Run t(r);
    t.loop->Run(nullptr);
    EXPECT_EQ(t.loop->episodes(0), 14);  // 700 steps of 50-step episodes
    EXPECT_NE(t.learner().param_noise()->sigma(0), 0.05);  // the rule ran
    return std::make_pair(t.loop->curve().back().returns, Values(t.td3().actor()));
  };
  EXPECT_EQ(run(1), run(2));
}

}  // namespace
}  // namespace apb::rl
