// TD3: targets on a hand-made batch, learning on a tiny task, determinism.
#include "rl/algos/td3.h"

#include <cmath>

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include "rl/algos/td3_learner.h"

namespace apb::rl {
namespace {

// Makes every target critic output the constant c: zero weights, last bias c.
void MakeConstantCritic(nn::TwinCritic& q, float c) {
  for (float& w : q.params().values()) w = 0.0f;
  for (int head = 0; head < 2; ++head) {
    nn::Mlp& mlp = q.q(head);
    for (int k = 0; k < q.config().num_tasks; ++k) mlp.layer(mlp.num_layers() - 1).Bias(k)[0] = c;
  }
}

TEST(Td3Test, TargetsBootstrapThroughTruncationAndStopAtTermination) {
  Td3Config c;
  c.num_tasks = 2;
  c.obs_dim = 3;
  c.act_dim = 2;
  c.hidden = {8};
  c.batch_size = 2;
  c.discount = 0.9;
  Td3 td3(c);
  MakeConstantCritic(td3.critic_target(), 5.0f);
  StackedBatch batch(2, 2, 3, 2);
  batch.reward = {1.0f, -2.0f, 0.5f, 3.0f};
  batch.not_terminated = {1.0f, 0.0f, 1.0f, 0.0f};  // rows 1, 3 terminated; others incl. truncated
  for (float& x : batch.next_obs) x = 0.3f;
  td3.ComputeTargets(batch);
  const float* y = td3.targets().data;
  EXPECT_FLOAT_EQ(y[0], 1.0f + 0.9f * 5.0f);
  EXPECT_FLOAT_EQ(y[1], -2.0f);
  EXPECT_FLOAT_EQ(y[2], 0.5f + 0.9f * 5.0f);
  EXPECT_FLOAT_EQ(y[3], 3.0f);
}

TEST(Td3Test, TargetUsesTheSmallerTwin) {
  Td3Config c;
  c.num_tasks = 1;
  c.obs_dim = 2;
  c.act_dim = 1;
  c.hidden = {4};
  c.batch_size = 1;
  c.discount = 0.5;
  Td3 td3(c);
  MakeConstantCritic(td3.critic_target(), 2.0f);
  nn::Mlp& q2 = td3.critic_target().q(1);
  q2.layer(q2.num_layers() - 1).Bias(0)[0] = -4.0f;
  StackedBatch batch(1, 1, 2, 1);
  batch.reward = {1.0f};
  batch.not_terminated = {1.0f};
  td3.ComputeTargets(batch);
  EXPECT_FLOAT_EQ(td3.targets().data[0], 1.0f + 0.5f * -4.0f);
}

Td3RunConfig PointReachRun(uint64_t seed, int num_threads) {
  Td3RunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.0, 1.0};  // two independent learners, two goals
  r.loop.steps = 4000;
  r.loop.start_steps = 500;
  r.loop.eval_every = 1000;
  r.loop.eval_episodes = 3;
  r.loop.buffer_size = 10000;
  r.loop.seed = seed;
  r.loop.num_threads = num_threads;
  r.learner.td3.hidden = {64, 64};
  r.learner.td3.batch_size = 64;
  r.learner.td3.actor_lr = 1e-3f;
  r.learner.td3.critic_lr = 1e-3f;
  return r;
}

TEST(Td3Test, LearnsToReachThePointTarget) {
  const auto loop = MakeTd3Loop(PointReachRun(1, 0));
  loop->Run(nullptr);
  const auto& curve = loop->curve();
  ASSERT_EQ(curve.size(), 5u);  // steps 0, 1000, ..., 4000
  // Doing nothing costs about -0.5 per step over 50 steps (-25); the best PD controller we
  // found (kp 5, kd 2) scores -11.7, since the mass needs about a second to get there.
  EXPECT_LT(curve.front().Mean(), -20.0);
  for (double r : curve.back().returns) EXPECT_GT(r, -16.0);
}

TEST(Td3Test, SameSeedSameCurveOnAnyThreadCount) {
  Td3RunConfig a = PointReachRun(3, 1), b = PointReachRun(3, 2);
  a.loop.steps = b.loop.steps = 1200;
  const auto ta = MakeTd3Loop(a), tb = MakeTd3Loop(b);
  ta->Run(nullptr);
  tb->Run(nullptr);
  ASSERT_EQ(ta->curve().size(), tb->curve().size());
  for (size_t i = 0; i < ta->curve().size(); ++i)
    EXPECT_EQ(ta->curve()[i].returns, tb->curve()[i].returns) << i;
  const auto pa = ta->learner_as<Td3Learner>().td3().actor().params().values();
  const auto pb = tb->learner_as<Td3Learner>().td3().actor().params().values();
  EXPECT_TRUE(std::equal(pa.begin(), pa.end(), pb.begin()));
}

TEST(Td3Test, ThreadCountBoundsTheLearningToo) {
  Td3RunConfig r = PointReachRun(3, 1);
  r.loop.steps = 600;  // past start_steps, so that updates run
  const auto loop = MakeTd3Loop(r);
  size_t seen = 0;
  loop->Run([&](const RunProgress&) {
    seen = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
  });
  EXPECT_EQ(seen, 1u);
}

}  // namespace
}  // namespace apb::rl
