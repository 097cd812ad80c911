// The offline loop with behaviour cloning: the same updates as TrainBc, evaluations on the
// loop's schedule at the protocol's horizon, and a checkpoint that resumes bit-identically.
#include "rl/algos/bc.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/rng.h"

namespace apb::rl {
namespace {

// Demonstrations with point-reach's widths (obs 4, act 2): a = W s, s ~ U(-1, 1)^4.
std::shared_ptr<storage::Dataset> Demos(int64_t n) {
  auto d = std::make_shared<storage::Dataset>();
  d->info = {"point-reach", 0.5, 1, "linear expert", 50, APB_VERSION, 4, 2};
  Rng rng(5);
  for (int64_t i = 0; i < n; ++i) {
    float s[4];
    for (float& x : s) x = static_cast<float>(rng.Uniform(-1.0, 1.0));
    d->observations.insert(d->observations.end(), s, s + 4);
    d->actions.push_back(0.3f * s[0] - 0.2f * s[2]);
    d->actions.push_back(-0.1f * s[1] + 0.4f * s[3]);
  }
  d->next_observations = d->observations;
  d->rewards.assign(n, 0.0f);
  d->terminals.assign(n, 0);
  d->timeouts.assign(n, 0);
  d->episode_starts = {0};
  return d;
}

BcConfig Small() {
  BcConfig c;
  c.mode = "full";
  c.seed = 3;
  c.batch = 128;
  c.updates = 300;
  c.learning_rate = 3e-3f;
  c.hidden = {32, 32};
  return c;
}

std::unique_ptr<OfflineLoop> MakeLoop(std::shared_ptr<const storage::Dataset> demos) {
  const BcConfig c = Small();
  OfflineConfig oc{.family = "point-reach", .params = {0.5}, .updates = c.updates,
                   .eval_every = 100, .eval_episodes = 2, .eval_horizon = 30, .seed = 3};
  return std::make_unique<OfflineLoop>(
      oc, std::make_unique<BcLearner>(c, demos, MakeBcPolicy(c, "point-reach", 4, 2, "")));
}

TEST(OfflineTest, BehaviourCloningMakesTheSameUpdatesAsTrainBc) {
  const auto demos = Demos(2000);
  const auto loop = MakeLoop(demos);
  loop->Run(nullptr);
  auto policy = MakeBcPolicy(Small(), "point-reach", 4, 2, "");
  const BcResult r = TrainBc(*demos, Small(), policy.get(), 1);
  ASSERT_EQ(loop->losses().size(), r.losses.size());
  for (size_t i = 0; i < r.losses.size(); ++i) EXPECT_EQ(loop->losses()[i], r.losses[i]) << i;
  const auto a = loop->learner_as<BcLearner>().policy().params().values();
  EXPECT_TRUE(std::equal(a.begin(), a.end(), policy->params().values().begin()));
  ASSERT_EQ(loop->curve().size(), 4u);  // updates 0, 100, 200, 300
  EXPECT_EQ(loop->curve().back().step, 300);
  EXPECT_LT(loop->losses().back(), 0.1 * loop->losses().front());
}

struct Killed {};

TEST(OfflineTest, CheckpointResumesBitIdentically) {
  const auto demos = Demos(2000);
  const std::string path = ::testing::TempDir() + "/offline_checkpoint.h5";
  const RunDescription run{"bc", "bc"};
  {
    const auto doomed = MakeLoop(demos);
    doomed->set_checkpoint_hook(100, [&] { doomed->SaveCheckpoint(path, run); });
    EXPECT_THROW(doomed->Run([](const RunProgress& p) { if (p.step >= 150) throw Killed{}; },
                             {}, 0.0),
                 Killed);
  }
  const auto resumed = MakeLoop(demos);
  resumed->LoadCheckpoint(path, run);
  EXPECT_EQ(resumed->step(), 100);
  resumed->Run(nullptr);
  const auto full = MakeLoop(demos);
  full->Run(nullptr);
  EXPECT_EQ(resumed->losses(), full->losses());
  ASSERT_EQ(resumed->curve().size(), full->curve().size());
  for (size_t i = 0; i < full->curve().size(); ++i)
    EXPECT_EQ(resumed->curve()[i].returns, full->curve()[i].returns) << i;
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace apb::rl
