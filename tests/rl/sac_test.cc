// SAC: learns point-reach in seconds, the same curve on 1 and 2 threads, the temperature
// follows its loss (or stays fixed), the V-network variant learns too and resumes from a
// checkpoint bit-identically, and its policy file is not mistaken for an APB policy.
#include "rl/algos/sac.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/expect_error.h"
#include "rl/policy_file.h"

namespace apb::rl {
namespace {

SacRunConfig PointReach(uint64_t seed, int threads) {
  SacRunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.0, 2.0};  // two independent learners, two goals
  r.loop.steps = 8000;
  r.loop.start_steps = 1000;
  r.loop.eval_every = 2000;
  r.loop.eval_episodes = 3;
  r.loop.buffer_size = 10000;
  r.loop.seed = seed;
  r.loop.num_threads = threads;
  r.sac.hidden = {64, 64};
  r.sac.batch_size = 64;
  r.sac.actor_lr = r.sac.critic_lr = r.sac.alpha_lr = 1e-3f;  // as td3_test.cc's TD3
  return r;
}

TEST(SacTest, LearnsToReachThePointTarget) {
  const auto loop = MakeSacLoop(PointReach(1, 0));
  loop->Run(nullptr);
  const auto& curve = loop->curve();
  ASSERT_EQ(curve.size(), 5u);
  // doing nothing scores about -25; TD3 reaches > -16 on this task (td3_test.cc)
  EXPECT_LT(curve.front().Mean(), -20.0);
  for (double r : curve.back().returns) EXPECT_GT(r, -16.0);
  // the temperature fell from 1 as the policy's entropy exceeded the target
  EXPECT_LT(loop->learner_as<SacLearner>().alpha(0), 0.5);
}

TEST(SacTest, SameSeedSameCurveOnAnyThreadCount) {
  SacRunConfig a = PointReach(3, 1), b = PointReach(3, 2);
  a.loop.steps = b.loop.steps = 1600;
  const auto ta = MakeSacLoop(a), tb = MakeSacLoop(b);
  ta->Run(nullptr);
  tb->Run(nullptr);
  ASSERT_EQ(ta->curve().size(), tb->curve().size());
  for (size_t i = 0; i < ta->curve().size(); ++i)
    EXPECT_EQ(ta->curve()[i].returns, tb->curve()[i].returns) << i;
  EXPECT_EQ(ta->learner_as<SacLearner>().alpha(1), tb->learner_as<SacLearner>().alpha(1));
}

TEST(SacTest, FixedTemperatureStaysAndTheValueVariantLearns) {
  SacRunConfig r = PointReach(2, 0);
  r.sac.value_network = true;
  r.sac.learn_alpha = false;
  r.sac.init_alpha = 0.05;
  const auto loop = MakeSacLoop(r);
  const double alpha0 = loop->learner_as<SacLearner>().alpha(0);
  EXPECT_NEAR(alpha0, 0.05, 1e-7);
  loop->Run(nullptr);
  EXPECT_EQ(loop->learner_as<SacLearner>().alpha(0), alpha0);
  for (double ret : loop->curve().back().returns) EXPECT_GT(ret, -16.0);
}

struct Killed {};

TEST(SacTest, CheckpointResumesBitIdentically) {
  SacRunConfig r = PointReach(5, 2);
  r.loop.steps = 900;
  r.loop.start_steps = 200;
  r.loop.eval_every = 300;
  r.loop.buffer_size = 500;  // the rings wrap before the kill
  r.sac.value_network = true;
  const std::string path = ::testing::TempDir() + "/sac_checkpoint.h5";
  const RunDescription run{"sac", "sac"};
  {
    const auto doomed = MakeSacLoop(r);
    doomed->set_checkpoint_hook(250, [&] { doomed->SaveCheckpoint(path, run); });
    EXPECT_THROW(doomed->Run([](const RunProgress& p) { if (p.step >= 620) throw Killed{}; },
                             {}, 0.0),
                 Killed);
  }
  const auto resumed = MakeSacLoop(r);
  resumed->LoadCheckpoint(path, run);
  EXPECT_EQ(resumed->step(), 500);
  resumed->Run(nullptr);
  const auto full = MakeSacLoop(r);
  full->Run(nullptr);
  ASSERT_EQ(resumed->curve().size(), full->curve().size());
  for (size_t i = 0; i < full->curve().size(); ++i)
    EXPECT_EQ(resumed->curve()[i].returns, full->curve()[i].returns) << i;
  SacNetworks& a = resumed->learner_as<SacLearner>().networks();
  SacNetworks& b = full->learner_as<SacLearner>().networks();
  EXPECT_TRUE(std::equal(a.actor_params.values().begin(), a.actor_params.values().end(),
                         b.actor_params.values().begin()));
  EXPECT_TRUE(std::equal(a.value_target_params.values().begin(),
                         a.value_target_params.values().end(),
                         b.value_target_params.values().begin()));

  // its policy file is refused by the APB/TD3 policy reader, by name
  const std::string policy = ::testing::TempDir() + "/sac_policy.h5";
  full->SavePolicy(policy);
  testing::ExpectErrorMentions([&] { LoadPolicy(policy); }, "sac");
  std::filesystem::remove(path);
  std::filesystem::remove(policy);
}

}  // namespace
}  // namespace apb::rl
