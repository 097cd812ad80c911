// The on-policy loop with VPG: learns point-reach, the same curve on 1 and 2 threads, fresh
// tasks every iteration (the same ones on any thread count), and a checkpoint that resumes
// bit-identically, resampled dynamics included.
#include "rl/algos/vpg.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/expect_error.h"

namespace apb::rl {
namespace {

VpgRunConfig PointReach(uint64_t seed, int threads) {
  VpgRunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.0, 2.0};  // two learners, two goals
  r.loop.envs_per_learner = 16;
  r.loop.rollout_steps = 50;   // one whole episode per iteration
  r.loop.steps = 50 * 120;
  r.loop.eval_every = 50 * 40;
  r.loop.eval_episodes = 4;
  r.loop.seed = seed;
  r.loop.num_threads = threads;
  r.vpg.hidden = {32, 32};
  return r;
}

TEST(OnPolicyTest, VpgLearnsToReachThePointTarget) {
  const auto loop = MakeVpgLoop(PointReach(1, 0));
  loop->Run(nullptr);
  const auto& curve = loop->curve();
  ASSERT_EQ(curve.size(), 4u);  // steps 0, 2000, 4000, 6000
  EXPECT_EQ(loop->iterations(), 120);
  // doing nothing scores about -25; TD3 and SAC reach > -16 here too (td3_test, sac_test)
  EXPECT_LT(curve.front().Mean(), -20.0);
  for (double r : curve.back().returns) EXPECT_GT(r, -16.0);
}

TEST(OnPolicyTest, SameSeedSameCurveOnAnyThreadCount) {
  VpgRunConfig a = PointReach(3, 1), b = PointReach(3, 2);
  a.loop.steps = b.loop.steps = 50 * 30;
  a.loop.eval_every = b.loop.eval_every = 500;
  const auto ta = MakeVpgLoop(a), tb = MakeVpgLoop(b);
  ta->Run(nullptr);
  tb->Run(nullptr);
  ASSERT_EQ(ta->curve().size(), tb->curve().size());
  for (size_t i = 0; i < ta->curve().size(); ++i)
    EXPECT_EQ(ta->curve()[i].returns, tb->curve()[i].returns) << i;
}

// Meta-RL rollouts: new training tasks every iteration on a family whose tasks change the
// dynamics, with rollouts that continue across iterations' boundaries when not reset.
VpgRunConfig Resampled(int threads) {
  VpgRunConfig r;
  r.loop.family = "hopper-rand-params";
  r.loop.params = {0.0, 1.0};
  r.loop.envs_per_learner = 2;
  r.loop.rollout_steps = 30;
  r.loop.resample_tasks = true;
  r.loop.steps = 300;
  r.loop.eval_every = 120;
  r.loop.eval_episodes = 1;
  r.loop.seed = 8;
  r.loop.num_threads = threads;
  r.vpg.hidden = {16, 16};
  r.vpg.value_steps = 2;
  return r;
}

TEST(OnPolicyTest, FreshTasksEveryIterationTheSameOnAnyThreadCount) {
  const auto one = MakeVpgLoop(Resampled(1)), two = MakeVpgLoop(Resampled(2));
  std::vector<std::vector<double>> tasks_one, tasks_two;
  one->Run([&](const RunProgress&) { tasks_one.push_back(one->current_params()); }, {}, 0.0);
  two->Run([&](const RunProgress&) { tasks_two.push_back(two->current_params()); }, {}, 0.0);
  EXPECT_EQ(tasks_one, tasks_two);
  ASSERT_GE(tasks_one.size(), 3u);
  EXPECT_NE(tasks_one[1], tasks_one[2]);
  for (double p : tasks_one.back()) EXPECT_TRUE(p >= -3.0 && p <= 2.1) << p;  // U(-3, 2.1)
  EXPECT_EQ(one->curve().back().returns, two->curve().back().returns);
}

struct Killed {};

TEST(OnPolicyTest, CheckpointResumesBitIdentically) {
  const VpgRunConfig r = Resampled(2);
  const std::string path = ::testing::TempDir() + "/on_policy_checkpoint.h5";
  const RunDescription run{"vpg", "vpg"};
  {
    const auto doomed = MakeVpgLoop(r);
    doomed->set_checkpoint_hook(90, [&] { doomed->SaveCheckpoint(path, run); });
    EXPECT_THROW(doomed->Run([](const RunProgress& p) { if (p.step >= 200) throw Killed{}; },
                             {}, 0.0),
                 Killed);
  }
  const auto resumed = MakeVpgLoop(r);
  resumed->LoadCheckpoint(path, run);
  EXPECT_EQ(resumed->step(), 180);
  resumed->Run(nullptr);
  const auto full = MakeVpgLoop(r);
  full->Run(nullptr);
  ASSERT_EQ(resumed->curve().size(), full->curve().size());
  for (size_t i = 0; i < full->curve().size(); ++i)
    EXPECT_EQ(resumed->curve()[i].returns, full->curve()[i].returns) << i;
  EXPECT_EQ(resumed->current_params(), full->current_params());
  const auto a = resumed->learner_as<VpgLearner>().policy_params().values();
  const auto b = full->learner_as<VpgLearner>().policy_params().values();
  EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin()));
  testing::ExpectErrorMentions([&] { MakeVpgLoop(r)->LoadCheckpoint(path, {"x", "other"}); },
                               "different run configuration");
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace apb::rl
