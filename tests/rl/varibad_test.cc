// The VariBAD learner on the on-policy loop: the belief carried across the episode boundary
// inside a meta-episode and reset at the next, the same curve and test (OOD) episodes on 1 and
// 2 threads, a checkpoint that resumes bit-identically after the run is killed, and the
// test's file and refusals.
#include "rl/algos/varibad.h"

#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include <gtest/gtest.h>

#include "common/expect_error.h"
#include "rl/algos/vpg.h"

namespace apb::rl {
namespace {

// point-reach tasks drawn fresh every iteration; one iteration = one meta-episode of 2
// episodes of 50 steps.
VaribadRunConfig Small(int threads) {
  VaribadRunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.0, 0.0, 0.0};  // three task slots
  r.loop.envs_per_learner = 1;
  r.loop.rollout_steps = 100;
  r.loop.resample_tasks = true;
  r.loop.steps = 100 * 6;
  r.loop.eval_every = 200;
  r.loop.eval_episodes = 2;
  r.loop.test_params = {1.5 * 3.141592653589793, 0.5};  // the OOD goal and one more
  r.loop.test_episodes = 3;
  r.loop.seed = 4;
  r.loop.num_threads = threads;
  VaribadConfig& v = r.varibad;
  v.policy_hidden = {16, 16};
  v.ppo.minibatches = 4;
  v.buffer_trajectories = 8;
  v.vae.encoder = {.action_embed = 4, .state_embed = 4, .reward_embed = 4, .hidden = 8,
                   .latent = 2};
  v.vae.decoder_hidden = {8};
  v.vae.batch = 3;
  v.vae.elbo_samples = 5;
  v.vae.decode_samples = 5;
  v.vae.tbptt = 30;
  return r;
}

TEST(Varibad, BeliefCarriesAcrossTheEpisodeBoundaryAndResetsToThePrior) {
  const VaribadRunConfig r = Small(1);
  VaribadLearner learner(r.varibad, LearnerDimsFor(r.loop), 1, r.loop.rollout_steps);
  const VaribadEncoder& enc = learner.vae().encoder();
  nn::RowMatrix prior(3, 2 * enc.latent());
  enc.Prior(nn::View(prior));
  EXPECT_EQ(learner.belief(), prior);
  const int ds = LearnerDimsFor(r.loop).obs_dim, da = LearnerDimsFor(r.loop).act_dim;
  std::vector<float> obs(3 * ds, 0.1f), act(3 * da, 0.3f), rew = {-1.0f, -0.5f, 0.2f};
  std::vector<float> next(3 * ds, 0.2f);
  std::vector<uint8_t> no(3, 0), ended = {1, 1, 1};
  // two steps; every episode ends (is truncated) at the first
  learner.ObserveContext({3, ds, da, obs, act, rew, next, no, ended});
  const nn::RowMatrix after_one = learner.belief();
  learner.ObserveContext({3, ds, da, next, act, rew, obs, no, no});
  // the same two transitions as one sequence from the zero state
  VaribadEncoderCache cache = enc.MakeCache(2, 3);
  std::vector<float> a2 = act, r2 = rew, s2 = next;
  a2.insert(a2.end(), act.begin(), act.end());
  r2.insert(r2.end(), rew.begin(), rew.end());
  s2.insert(s2.end(), obs.begin(), obs.end());
  enc.Forward({a2.data(), 6, da}, {r2.data(), 6, 1}, {s2.data(), 6, ds}, 2, cache);
  const nn::ConstMatrixView seq = enc.Beliefs(cache, 2, 3);
  for (int64_t i = 0; i < learner.belief().size(); ++i) {
    EXPECT_EQ(after_one.data()[i], seq.data[3 * 2 * enc.latent() + i]);
    EXPECT_EQ(learner.belief().data()[i], seq.data[6 * 2 * enc.latent() + i]);
  }
  EXPECT_NE(after_one, prior);
  learner.ResetContext(3);
  EXPECT_EQ(learner.belief(), prior);
}

TEST(Varibad, SameSeedSameCurveOnOneAndTwoThreads) {
  const auto one = MakeVaribadLoop(Small(1)), two = MakeVaribadLoop(Small(2));
  one->Run(nullptr);
  two->Run(nullptr);
  ASSERT_EQ(one->curve().size(), 4u);  // steps 0, 200, 400, 600
  for (size_t i = 0; i < one->curve().size(); ++i)
    EXPECT_EQ(one->curve()[i].returns, two->curve()[i].returns) << i;
  ASSERT_EQ(one->test_returns().size(), 4u);  // one test per evaluation
  for (const auto& r : one->test_returns()) EXPECT_EQ(r.size(), 2u * 3u);  // tasks x episodes
  EXPECT_EQ(one->test_returns(), two->test_returns());
  EXPECT_EQ(one->eval_returns(), two->eval_returns());
  EXPECT_NE(one->test_returns()[0][0], one->test_returns()[0][3]);  // two tasks, not one
  const auto& va = one->learner_as<VaribadLearner>();
  const auto& vb = two->learner_as<VaribadLearner>();
  EXPECT_EQ(va.last_vae_loss().total, vb.last_vae_loss().total);
  EXPECT_GT(va.last_vae_loss().total, 0.0);
  const auto a = const_cast<VaribadVae&>(va.vae()).params().values();
  const auto b = const_cast<VaribadVae&>(vb.vae()).params().values();
  EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin()));
}

struct Killed {};

TEST(Varibad, CheckpointResumesBitIdenticallyAfterAKill) {
  const VaribadRunConfig r = Small(2);
  const std::string path = ::testing::TempDir() + "/varibad_checkpoint.h5";
  const RunDescription run{"varibad", "varibad"};
  {
    const auto doomed = MakeVaribadLoop(r);
    doomed->set_checkpoint_hook(300, [&] { doomed->SaveCheckpoint(path, run); });
    EXPECT_THROW(doomed->Run([](const RunProgress& p) { if (p.step >= 400) throw Killed{}; },
                             {}, 0.0),
                 Killed);
  }
  const auto resumed = MakeVaribadLoop(r);
  resumed->LoadCheckpoint(path, run);
  EXPECT_EQ(resumed->step(), 300);
  resumed->Run(nullptr);
  const auto full = MakeVaribadLoop(r);
  full->Run(nullptr);
  ASSERT_EQ(resumed->curve().size(), full->curve().size());
  for (size_t i = 0; i < full->curve().size(); ++i)
    EXPECT_EQ(resumed->curve()[i].returns, full->curve()[i].returns) << i;
  EXPECT_EQ(resumed->test_returns(), full->test_returns());
  EXPECT_EQ(resumed->eval_returns(), full->eval_returns());
  const auto& va = resumed->learner_as<VaribadLearner>();
  const auto& vb = full->learner_as<VaribadLearner>();
  EXPECT_EQ(va.last_vae_loss().total, vb.last_vae_loss().total);
  std::filesystem::remove(path);
}

TEST(Varibad, TestEpisodesFileHasEveryEvaluationTaskAndEpisode) {
  VaribadRunConfig r = Small(1);
  r.loop.steps = 200;
  const auto loop = MakeVaribadLoop(r);
  loop->Run(nullptr);
  const std::string dir = ::testing::TempDir();
  loop->WriteFinalFiles(dir);
  std::ifstream in(dir + "/adaptation.csv");
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "train_env_steps,test_param,episode,test_steps,return");
  std::vector<std::string> rows;
  while (std::getline(in, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 2u * 2u * 3u);  // evaluations at steps 0 and 200 x tasks x episodes
  EXPECT_EQ(rows[0].substr(0, rows[0].rfind(',')), "0,4.71239,1,50");
  EXPECT_EQ(rows[11].substr(0, rows[11].rfind(',')), "200,0.5,3,150");
  const double last = std::stod(rows[11].substr(rows[11].rfind(',') + 1));
  EXPECT_NEAR(last, loop->test_returns()[1][5], 1e-6 * (1.0 + std::abs(last)));
  std::filesystem::remove(dir + "/adaptation.csv");
  // the training tasks' episodes: the curve is their mean per learner
  std::ifstream train(dir + "/eval_episodes.csv");
  rows.clear();
  while (std::getline(train, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 1u + 2u * 3u * 2u);  // header; evaluations x learners x 2 episodes
  for (size_t i = 0; i < loop->curve().size(); ++i) {
    const std::vector<double>& r = loop->eval_returns()[i];
    ASSERT_EQ(r.size(), 3u * 2u);
    for (size_t l = 0; l < 3; ++l)
      EXPECT_NEAR(loop->curve()[i].returns[l], (r[l * 2] + r[l * 2 + 1]) / 2, 1e-9) << i << " " << l;
  }
  std::filesystem::remove(dir + "/eval_episodes.csv");
}

TEST(Varibad, TestTasksMustFitThePolicy) {
  VaribadRunConfig r = Small(1);
  r.loop.test_family = "cheetah-vel";  // 17 observation columns, 6 actions
  apb::testing::ExpectErrorMentions([&] { MakeVaribadLoop(r); }, "test_family cheetah-vel");
  r.loop.test_params.clear();
  apb::testing::ExpectErrorMentions([&] { MakeVaribadLoop(r); }, "without test_params");
}

TEST(Varibad, ALearnerWithNetworksPerTaskHasNoTestOnOtherTasks) {
  VpgRunConfig v;
  v.loop = Small(1).loop;
  apb::testing::ExpectErrorMentions([&] { MakeVpgLoop(v); }, "evaluated on its training tasks only");
}

// Two goals of point-reach, 45° and 135° on the circle of radius 0.5, 8 task slots each (no
// resampling); the test: 4 environments per goal, 3 consecutive episodes with the belief
// carried.
VaribadRunConfig TwoGoals() {
  const double g0 = 0.25 * std::numbers::pi, g1 = 0.75 * std::numbers::pi;
  VaribadRunConfig r;
  r.loop.family = "point-reach";
  r.loop.params.clear();
  for (int i = 0; i < 8; ++i) r.loop.params.insert(r.loop.params.end(), {g0, g1});
  r.loop.envs_per_learner = 1;
  r.loop.rollout_steps = 100;
  r.loop.resample_tasks = false;
  r.loop.steps = 300000;
  r.loop.eval_every = 300000;
  r.loop.eval_episodes = 2;
  r.loop.test_params = {g0, g0, g0, g0, g1, g1, g1, g1};
  r.loop.test_episodes = 3;
  r.loop.seed = 2;
  VaribadConfig& v = r.varibad;
  v.policy_hidden = {64, 64};
  v.buffer_trajectories = 200;
  v.ppo.clip = 0.05;
  v.ppo.epochs = 4;
  v.ppo.minibatches = 4;
  v.ppo.learning_rate = 3e-4;
  v.vae.encoder = {.action_embed = 8, .state_embed = 16, .reward_embed = 8, .hidden = 64,
                   .latent = 5};
  v.vae.decoder_hidden = {32, 32};
  v.vae.batch = 10;
  v.vae.elbo_samples = 50;
  v.vae.decode_samples = 50;
  v.vae.tbptt = 100;
  return r;
}

// Too slow for ctest (3 000 iterations: about 70 s on one thread at load 4), so disabled; run
//   rl_varibad_test --gtest_also_run_disabled_tests --gtest_filter='*TwoGoal*'
// Doing nothing scores about -25 per 50-step episode; heading for the midpoint of the two
// goals about -18, for the wrong goal about -35. The policy with the prior belief heads for
// one goal; from the second episode on the belief must have found the other one too. Seed 2
// with apb varibad at the same settings (docs/results.md, "VariBAD on two goals"): first
// episode -12.4 and -15.8, second -8.0 and -9.2. With PPO's default clip 0.1 instead of 0.05
// (learning rate 3e-4 or 7e-4) the same setup found both goals at some evaluations and lost
// one at others.
TEST(Varibad, DISABLED_TwoGoalPointReachFindsTheGoalInTheSecondEpisode) {
  const auto loop = MakeVaribadLoop(TwoGoals());
  loop->Run(nullptr);
  const std::vector<double>& r = loop->test_returns().back();  // (8 environments x 3 episodes)
  double first[2] = {0, 0}, second[2] = {0, 0};
  for (int e = 0; e < 8; ++e) {
    first[e / 4] += r[e * 3] / 4;
    second[e / 4] += r[e * 3 + 1] / 4;
  }
  for (int goal = 0; goal < 2; ++goal) {
    EXPECT_GT(second[goal], -13.0) << "goal " << goal << ", first episode " << first[goal];
  }
  // the goal the prior belief misses gains from the context
  const int missed = first[0] < first[1] ? 0 : 1;
  EXPECT_GT(second[missed], first[missed] + 3.0);
}

TEST(Varibad, AnIterationMustBeAWholeMetaEpisode) {
  VaribadRunConfig r = Small(1);
  r.loop.steps = 150;
  apb::testing::ExpectErrorMentions([&] { MakeVaribadLoop(r); }, "multiple of rollout_steps");
}

}  // namespace
}  // namespace apb::rl
