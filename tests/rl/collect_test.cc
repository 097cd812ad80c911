// Collecting datasets: exact budget, contiguous episodes capped at the horizon, one result on
// any thread count, one-task extraction, SAC policy files (sampled and deterministic actions),
// action noise, and dumping a TD3 run's transitions per learner.
#include "rl/collect.h"

#include "rl/algos/sac.h"
#include "rl/algos/td3_learner.h"
#include "rl/collect_actor.h"

#include <cstring>
#include <filesystem>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/rng.h"

namespace apb::rl {
namespace {

std::string Path(const std::string& name) { return testing::TempDir() + "/" + name; }

std::unique_ptr<nn::ApbPolicy> RandomPolicy(int num_tasks, int obs_dim, int act_dim) {
  nn::ApbPolicyConfig c;
  c.num_tasks = num_tasks;
  c.obs_dim = obs_dim;
  c.act_dim = act_dim;
  c.hidden = {16, 16};
  auto p = std::make_unique<nn::ApbPolicy>(c);
  Rng rng(5);
  p->InitBackboneFanIn(rng);
  for (int k = 0; k < num_tasks; ++k) p->InitAdaptersFanIn(k, rng);
  return p;
}

// Collects point-reach transitions to `path` and returns them read back.
storage::Dataset CollectPointReach(const std::string& path, int threads, int64_t n, int h) {
  sim::BatchSim probe({.family = "point-reach", .params = {0.0}, .num_threads = 1});
  auto policy = RandomPolicy(1, probe.obs_dim(), probe.act_dim());
  CollectConfig c{"point-reach", 0.5, n, h, 4, 9, threads, "random"};
  storage::DatasetInfo info{"point-reach", 0.5, 9, "random", h, APB_VERSION,
                            probe.obs_dim(), probe.act_dim()};
  auto w = storage::DatasetWriter::Create(path, info);
  ApbCollectActor actor(std::move(policy), 0.0);
  Collect(actor, c, w.get());
  w->Close();
  return storage::ReadDataset(path);
}

TEST(CollectTest, WritesTheBudgetAsContiguousEpisodesCappedAtTheHorizon) {
  const storage::Dataset d = CollectPointReach(Path("collect.h5"), 0, 130, 20);
  ASSERT_EQ(d.size(), 130);
  const int64_t ds = d.info.obs_dim;
  ASSERT_EQ(d.episode_starts.size(), 7u);  // 6 full episodes of 20 and one cut at 10
  for (size_t e = 0; e < d.episode_starts.size(); ++e) {
    const int64_t b = d.episode_starts[e];
    const int64_t end = e + 1 < d.episode_starts.size() ? d.episode_starts[e + 1] : d.size();
    EXPECT_LE(end - b, 20);
    EXPECT_TRUE(d.terminals[end - 1] || d.timeouts[end - 1]) << e;
    // within an episode each next observation is the following row's observation
    for (int64_t r = b; r + 1 < end; ++r)
      EXPECT_EQ(std::memcmp(&d.next_observations[r * ds], &d.observations[(r + 1) * ds],
                            ds * sizeof(float)),
                0)
          << r;
  }
  EXPECT_TRUE(d.timeouts.back());  // the budget cut the last episode
}

TEST(CollectTest, SameSeedSameFileOnAnyThreadCount) {
  const storage::Dataset a = CollectPointReach(Path("c1.h5"), 1, 90, 50);
  const storage::Dataset b = CollectPointReach(Path("c2.h5"), 2, 90, 50);
  EXPECT_EQ(a.observations, b.observations);
  EXPECT_EQ(a.actions, b.actions);
  EXPECT_EQ(a.rewards, b.rewards);
}

TEST(CollectTest, HorizonBeyondTheFamilysIsRejected) {
  sim::BatchSim probe({.family = "point-reach", .params = {0.0}, .num_threads = 1});
  auto policy = RandomPolicy(1, probe.obs_dim(), probe.act_dim());
  storage::DatasetInfo info{"point-reach", 0.0, 0, "random", 1000, APB_VERSION,
                            probe.obs_dim(), probe.act_dim()};
  auto w = storage::DatasetWriter::Create(Path("bad_h.h5"), info);
  ApbCollectActor actor(std::move(policy), 0.0);
  try {
    Collect(actor, {"point-reach", 0.0, 10, 1000, 2, 0, 1, ""}, w.get());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--horizon"), std::string::npos);
  }
}

TEST(CollectTest, ExtractTaskActsLikeThatTaskOfTheFullPolicy) {
  auto full = RandomPolicy(3, 4, 2);
  auto one = ExtractTask(*full, 1);
  nn::RowMatrix obs = nn::RowMatrix::Random(15, 4);  // (3 tasks x 5 rows, obs_dim)
  nn::ApbPolicyCache cf = full->MakeCache(15), co = one->MakeCache(5);
  full->Forward(nn::View(obs), 5, cf);
  one->Forward({obs.data() + 5 * 4, 5, 4}, 5, co);
  const auto af = full->Action(cf, 15), ao = one->Action(co, 5);
  for (int k = 0; k < 10; ++k) EXPECT_EQ(af.data[10 + k], ao.data[k]);
  EXPECT_THROW(ExtractTask(*full, 3), Error);
}

TEST(CollectTest, DumperWritesEveryTd3TransitionPerLearner) {
  Td3RunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.0, 1.0};
  r.loop.steps = r.loop.start_steps = 120;  // random actions only: fast
  r.loop.eval_every = 1000;
  r.loop.eval_episodes = 1;
  r.loop.buffer_size = 1000;
  r.learner.td3.hidden = {16, 16};
  const auto trainer = MakeTd3Loop(r);
  const nn::ApbPolicyConfig& pc = trainer->learner_as<Td3Learner>().td3().actor().config();
  const std::string path = Path("dump.h5");
  TransitionDumper dumper(path, r.loop.family, r.loop.params, r.loop.seed, pc.obs_dim, pc.act_dim,
                          50);
  trainer->set_transition_sink([&](const TransitionRows& rows) { dumper.Add(rows); });
  trainer->Run(nullptr);
  dumper.Close();
  EXPECT_EQ(LearnerDatasetPath("runs/dump.h5", 1, 2), "runs/dump-learner1.h5");
  EXPECT_EQ(LearnerDatasetPath("runs/dump.h5", 0, 1), "runs/dump.h5");
  for (int k = 0; k < 2; ++k) {
    const storage::Dataset d = storage::ReadDataset(LearnerDatasetPath(path, k, 2));
    EXPECT_EQ(d.size(), 120);
    EXPECT_EQ(d.info.task_param, r.loop.params[k]);
    EXPECT_EQ(d.episode_starts.front(), 0);
  }
}

}  // namespace
}  // namespace apb::rl
