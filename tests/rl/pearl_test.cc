// PEARL: the critic's observation gradient (SAC's d_obs) and the encoder's gradient through the
// critic loss against finite differences of the real update, SAC's update split into parts
// against the whole one, the same curve on 1 and 2 threads,
// a checkpoint resumes bit-identically, bad configurations are refused; the two-goal
// point-reach inference check runs outside ctest (too slow, see there).
#include "rl/algos/pearl_loop.h"

#include <filesystem>
#include <numbers>

#include <gtest/gtest.h>

#include "../nn/test_util.h"
#include "common/expect_error.h"
#include "dist/tree_sum.h"

namespace apb::rl {
namespace {

constexpr int kObs = 4, kAct = 2;

// Random transitions in every task's buffers.
void Fill(MultiTaskReplay& replay, int per_task, Rng& rng) {
  std::vector<float> o(kObs), a(kAct), no(kObs);
  for (int k = 0; k < replay.num_tasks(); ++k)
    for (int i = 0; i < per_task; ++i) {
      for (float& v : o) v = static_cast<float>(rng.Normal());
      for (float& v : a) v = static_cast<float>(rng.Uniform(-1, 1));
      for (float& v : no) v = static_cast<float>(rng.Normal());
      replay.mutable_task(k).Add(o, a, static_cast<float>(rng.Normal()), no, false, false);
    }
}

PearlConfig SmallPearl() {
  PearlConfig c;
  c.encoder_hidden = {16, 16};
  c.policy_hidden = {16, 16};
  c.meta_batch = 3;
  c.embedding_batch = 6;
  c.latent = 3;
  return c;
}

SacConfig SmallSac() {
  SacConfig s = PearlSacDefaults();
  s.hidden = {16, 16};
  s.batch_size = 8;
  return s;
}

// One learner's batch of uniform(-1, 1) transitions, none terminal.
StackedBatch RandomBatch(int rows, int obs_dim, uint64_t seed) {
  StackedBatch batch(1, rows, obs_dim, kAct);
  Rng rng(seed);
  for (auto* v : {&batch.obs, &batch.action, &batch.reward, &batch.next_obs})
    for (float& x : *v) x = static_cast<float>(rng.Uniform(-1, 1));
  for (float& x : batch.not_terminated) x = 1.0f;
  return batch;
}

TEST(PearlTest, SacObservationGradientMatchesFiniteDifferences) {
  SacConfig s = SmallSac();
  s.batch_size = 12;
  const LearnerDims dims{1, kObs + 3, kAct, 7};
  StackedBatch batch = RandomBatch(s.batch_size, dims.obs_dim, 3);
  nn::RowMatrix d_obs(batch.rows(), dims.obs_dim);
  SacLearner learner(s, dims);
  std::vector<float> parts(3 * learner.CriticPartSize());  // the batch as 3 parts of 4 rows
  learner.CriticPartGrads(batch, batch.rows(), 4, parts.data(), learner.CriticPartSize(),
                          nn::View(d_obs));
  // the update's return value is the critic loss before its step: a function of obs
  auto loss = [&] { return SacLearner(s, dims).UpdateFromBatch(batch); };
  nn::testing::ExpectGradient(batch.obs, {d_obs.data(), static_cast<size_t>(d_obs.size())}, loss,
                              {.eps = 2e-3, .atol = 2e-3, .rtol = 2e-2}, "d critic loss / d obs");
}

// The parts' critic gradients add up to the whole batch's (up to rounding: other sums), and
// their squared errors to its loss.
TEST(PearlTest, SacCriticPartsSumToTheWholeUpdate) {
  SacConfig s = SmallSac();
  s.batch_size = 12;
  const LearnerDims dims{1, kObs + 3, kAct, 9};
  StackedBatch batch = RandomBatch(s.batch_size, dims.obs_dim, 4);
  SacLearner whole(s, dims), split(s, dims);
  const double loss = whole.UpdateFromBatch(batch);
  const int64_t size = split.CriticPartSize();
  std::vector<float> parts(3 * size), sum(size);
  nn::RowMatrix d_obs(batch.rows(), dims.obs_dim);
  split.CriticPartGrads(batch, batch.rows(), 4, parts.data(), size, nn::View(d_obs));
  dist::TreeSum(parts, size, sum);
  const auto& want = whole.networks().critic.params().grads();
  ASSERT_EQ(want.size(), sum.size());
  double max_abs = 0.0;
  for (size_t i = 0; i < sum.size(); ++i) {
    EXPECT_NEAR(sum[i], want[i], 1e-5 + 1e-5 * std::abs(want[i])) << i;
    max_abs = std::max(max_abs, std::abs(double(want[i])));
  }
  EXPECT_GT(max_abs, 1e-3);
  const double parts_loss =
      (split.SquaredErrors(0, 4) + split.SquaredErrors(4, 4) + split.SquaredErrors(8, 4)) / 12;
  EXPECT_NEAR(parts_loss, loss, 1e-9 * loss);
}

TEST(PearlTest, EncoderGradientThroughTheCriticMatchesFiniteDifferences) {
  const PearlConfig c = SmallPearl();
  SacConfig s = SmallSac();
  // the target V'(s', z) sees z too, without a gradient (oyster's no_grad): γ = 0 takes it out
  // of the loss, so that the finite differences measure what the update differentiates
  s.discount = 0.0;
  const PearlDims dims{kObs, kAct, 4, 11};
  MultiTaskReplay rl(4, 100, kObs, kAct), enc(4, 100, kObs, kAct);
  Rng rng(5);
  Fill(rl, 50, rng);
  Fill(enc, 20, rng);
  PearlLearner probe(c, s, dims);
  std::vector<float> weights(probe.encoder_params().values().begin(),
                             probe.encoder_params().values().end());
  // the encoder's loss, critic loss + kl_lambda KL, at the encoder weights `weights`, all
  // samples and noise as in the analytic update (a fresh learner of the same seed)
  auto loss = [&] {
    PearlLearner l(c, s, dims);
    std::copy(weights.begin(), weights.end(), l.encoder_params().values().begin());
    const double q = l.Update(rl, enc);
    return q + c.kl_lambda * l.last_kl();
  };
  probe.Update(rl, enc);
  const std::vector<float> analytic(probe.encoder_params().grads().begin(),
                                    probe.encoder_params().grads().end());
  nn::testing::ExpectGradient(weights, analytic, loss,
                              {.eps = 2e-3, .atol = 2e-3, .rtol = 3e-2, .max_checks = 120},
                              "d (critic loss + KL) / d encoder");
}

TEST(PearlTest, ZGradientsSumEachTasksRows) {
  nn::RowMatrix d_obs(4, 3);  // 2 tasks x 2 rows, obs_dim 1, latent 2
  d_obs << 9, 1, 2, 9, 3, 4, 9, 5, 6, 9, 7, 8;
  nn::RowMatrix d_z(2, 2);
  PearlLearner::SumZGradients(nn::View(d_obs), 2, 1, nn::View(d_z));
  EXPECT_EQ(d_z(0, 0), 4);
  EXPECT_EQ(d_z(0, 1), 6);
  EXPECT_EQ(d_z(1, 0), 12);
  EXPECT_EQ(d_z(1, 1), 14);
}

// Two goals on point-reach's circle, the test tasks the training ones.
PearlRunConfig TwoGoals(uint64_t seed, int threads) {
  PearlRunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.25 * std::numbers::pi, 0.75 * std::numbers::pi};
  r.loop.test_params = r.loop.params;
  r.loop.iterations = 30;
  r.loop.initial_steps = 200;
  r.loop.tasks_per_iteration = 2;
  r.loop.prior_steps = 100;
  r.loop.extra_posterior_steps = 100;
  r.loop.train_steps = 100;
  r.loop.buffer_size = 20000;
  r.loop.eval_every = 10;
  r.loop.eval_episodes = 3;
  r.loop.seed = seed;
  r.loop.num_threads = threads;
  r.pearl.encoder_hidden = {64, 64};
  r.pearl.policy_hidden = {64, 64};
  r.pearl.meta_batch = 2;
  r.pearl.embedding_batch = 50;
  r.sac.hidden = {64, 64};
  r.sac.batch_size = 128;
  r.sac.actor_lr = r.sac.critic_lr = 1e-3f;
  r.pearl.encoder_lr = 1e-3f;
  return r;
}

TEST(PearlTest, SameSeedSameCurveOnAnyThreadCount) {
  PearlRunConfig a = TwoGoals(3, 1), b = TwoGoals(3, 2);
  a.loop.iterations = b.loop.iterations = 3;
  a.loop.eval_every = b.loop.eval_every = 1;
  PearlLoop la(a), lb(b);
  la.Run(nullptr);
  lb.Run(nullptr);
  ASSERT_EQ(la.curve().size(), 4u);
  ASSERT_EQ(la.curve().size(), lb.curve().size());
  for (size_t i = 0; i < la.curve().size(); ++i) {
    EXPECT_EQ(la.curve()[i].step, lb.curve()[i].step);
    EXPECT_EQ(la.eval_episode_returns()[i], lb.eval_episode_returns()[i]) << i;
  }
  const auto& pa = la.learner().encoder_params().values();
  const auto& pb = lb.learner().encoder_params().values();
  EXPECT_TRUE(std::equal(pa.begin(), pa.end(), pb.begin()));
  // iteration 0: 200 initial + 200 per task per iteration, 2 tasks
  EXPECT_EQ(la.env_steps(), 2 * 200 + 3 * 2 * 200);
}

struct Killed {};

TEST(PearlTest, CheckpointResumesBitIdentically) {
  PearlRunConfig r = TwoGoals(5, 2);
  r.loop.iterations = 5;
  r.loop.eval_every = 2;
  r.loop.train_steps = 30;
  const std::string path = ::testing::TempDir() + "/pearl_checkpoint.h5";
  const RunDescription run{"pearl", "pearl"};
  {
    PearlLoop doomed(r);
    doomed.set_checkpoint_hook(2, [&] { doomed.SaveCheckpoint(path, run); });
    EXPECT_THROW(doomed.Run([](const RunProgress& p) { if (p.step >= 3) throw Killed{}; }, {}, 0.0),
                 Killed);
  }
  PearlLoop resumed(r);
  resumed.LoadCheckpoint(path, run);
  EXPECT_EQ(resumed.step(), 2);
  resumed.Run(nullptr);
  PearlLoop full(r);
  full.Run(nullptr);
  ASSERT_EQ(resumed.curve().size(), full.curve().size());
  for (size_t i = 0; i < full.curve().size(); ++i) {
    EXPECT_EQ(resumed.curve()[i].step, full.curve()[i].step);
    EXPECT_EQ(resumed.eval_episode_returns()[i], full.eval_episode_returns()[i]) << i;
  }
  const auto& a = resumed.learner().sac().networks().actor_params.values();
  const auto& b = full.learner().sac().networks().actor_params.values();
  EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin()));
  // another configuration is refused by name
  PearlRunConfig other = r;
  other.pearl.kl_lambda = 1.0;
  PearlLoop wrong(other);
  apb::testing::ExpectErrorMentions(
      [&] { wrong.LoadCheckpoint(path, {"pearl", "pearl kl 1"}); }, "different run configuration");
  std::filesystem::remove(path);
}

TEST(PearlTest, BadConfigurationsAreRefusedByName) {
  PearlRunConfig r = TwoGoals(1, 1);
  r.loop.test_family = "no-such-family";
  apb::testing::ExpectErrorMentions([&] { PearlLoop l(r); }, "no-such-family");
  r = TwoGoals(1, 1);
  r.sac.value_network = false;
  apb::testing::ExpectErrorMentions([&] { PearlLoop l(r); }, "value_network");
  r = TwoGoals(1, 1);
  r.pearl.meta_batch = 0;
  apb::testing::ExpectErrorMentions([&] { PearlLoop l(r); }, "meta_batch");
}

// Too slow for ctest (200 iterations, 40 000 gradient steps: 2-4 minutes on 2 shared cores),
// so disabled; run it with
//   rl_pearl_test --gtest_also_run_disabled_tests --gtest_filter='*Infers*'
// With prior z the policy heads for one goal; after the two prior-z episodes the posterior of
// their transitions must find the other one too (seed 1, measured with apb pearl at the same
// settings: posterior episodes -12.0 and -13.9, against -28.7 and -25.9 for the prior-z episodes
// on the goal the prior policy misses; passed in 104 s at load 10). It learns late: at 40
// iterations (8 000 steps) the two goals' posteriors are still nearly equal.
// Those figures predate the per-slot update and per-task collection streams (issue 21, PEARL
// over MPI ranks); with them the test passed too (26 s at load 5).
TEST(PearlTest, DISABLED_InfersTheGoalFromContext) {
  PearlRunConfig config = TwoGoals(1, 0);
  config.loop.iterations = 200;
  config.loop.train_steps = 200;
  config.loop.eval_every = 200;
  config.sac.reward_scale = 10.0;  // point-reach's rewards are small: -0.5 per step at the start
  PearlLoop loop(config);
  loop.Run(nullptr);
  const std::vector<double>& r = loop.eval_episode_returns().back();  // (2 goals x 3 episodes)
  double prior = 0.0, posterior = 0.0;
  for (int goal = 0; goal < 2; ++goal) {
    // doing nothing scores about -25 on point-reach; the goals are 0.71 apart
    EXPECT_GT(r[goal * 3 + 2], -16.0) << "goal " << goal;
    prior += (r[goal * 3] + r[goal * 3 + 1]) / 4;
    posterior += r[goal * 3 + 2] / 2;
  }
  EXPECT_GT(posterior, prior + 4.0);
}

}  // namespace
}  // namespace apb::rl
