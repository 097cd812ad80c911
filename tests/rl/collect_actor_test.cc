// Collect's actors: learner k of an `apb sac` policy file acts like that learner of the SAC
// that wrote it, sampled actions differ from tanh(mean) and are the same bits on any thread
// count, Gaussian noise on an APB/TD3 actor, and files or flags of the wrong kind are refused
// by name.
#include "rl/collect_actor.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "common/error.h"
#include "rl/algos/sac.h"
#include "rl/collect.h"
#include "sim/batch_sim.h"

namespace apb::rl {
namespace {

std::string Path(const std::string& name) { return testing::TempDir() + "/" + name; }

const std::vector<double> kParams = {0.1, 0.5, 0.9};

sim::BatchSim Probe() { return sim::BatchSim({.family = "point-reach", .params = {0.0}}); }

// A freshly initialised 3-learner SAC on point-reach and its policy file at `path`.
std::unique_ptr<SacLearner> SacWithFile(const std::string& path) {
  sim::BatchSim probe = Probe();
  SacConfig c;
  c.hidden = {16, 16};
  c.batch_size = 4;
  auto sac = std::make_unique<SacLearner>(
      c, LearnerDims{3, probe.obs_dim(), probe.act_dim(), /*seed=*/7});
  sac->SavePolicy(path, "point-reach", kParams);
  return sac;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

storage::Dataset CollectSac(const std::string& policy, const std::string& out, int threads,
                            bool deterministic) {
  LoadedCollectActor a = LoadCollectActor(policy, {.learner = 2, .deterministic = deterministic});
  EXPECT_EQ(a.family, "point-reach");
  EXPECT_EQ(a.param, 0.9);
  CollectConfig c{a.family, a.param, 90, 20, 4, 3, threads, a.description};
  storage::DatasetInfo info{a.family, a.param, 3, a.description, 20, APB_VERSION,
                            a.actor->obs_dim(), a.actor->act_dim()};
  auto w = storage::DatasetWriter::Create(out, info);
  Collect(*a.actor, c, w.get());
  w->Close();
  return storage::ReadDataset(out);
}

TEST(CollectActorTest, SacLearnerOfTheFileActsLikeThatLearner) {
  const std::string file = Path("sac_policy.h5");
  auto sac = SacWithFile(file);
  const int64_t ds = sac->networks().actor.dims().front();
  const int64_t da = 2;
  nn::RowMatrix obs = nn::RowMatrix::Random(3 * 5, ds);  // (3 learners x 5 rows, obs_dim)
  nn::RowMatrix full(15, da), one(5, da);
  std::vector<Rng> rngs(15);
  sac->Act(nn::View(obs), 5, ActionMode::kDeterministic, rngs, nn::View(full));
  SacCollectActor actor(file, 1, /*stochastic=*/false);
  ASSERT_EQ(actor.act_dim(), da);
  actor.Act({obs.data() + 5 * ds, 5, ds}, {rngs.data(), 5}, nn::View(one));
  for (int r = 0; r < 5; ++r)
    for (int j = 0; j < da; ++j) EXPECT_EQ(one(r, j), full(5 + r, j)) << r;
}

TEST(CollectActorTest, SampledActionsDifferFromTheModeAndMatchOnAnyThreadCount) {
  const std::string file = Path("sac_policy2.h5");
  SacWithFile(file);
  const storage::Dataset s1 = CollectSac(file, Path("sac_s1.h5"), 1, false);
  const storage::Dataset s2 = CollectSac(file, Path("sac_s2.h5"), 2, false);
  const storage::Dataset d1 = CollectSac(file, Path("sac_d1.h5"), 1, true);
  EXPECT_EQ(s1.observations, s2.observations);
  EXPECT_EQ(s1.actions, s2.actions);
  EXPECT_EQ(s1.rewards, s2.rewards);
  EXPECT_EQ(s1.size(), 90);
  EXPECT_NE(s1.actions, d1.actions);
  for (float a : s1.actions) EXPECT_LE(std::abs(a), 1.0f);
  EXPECT_NE(s1.info.policy_source.find("sampled"), std::string::npos) << s1.info.policy_source;
  // the mode is the mode: two deterministic rollouts of one seed agree
  const storage::Dataset d2 = CollectSac(file, Path("sac_d2.h5"), 2, true);
  EXPECT_EQ(d1.actions, d2.actions);
}

TEST(CollectActorTest, NoiseOnAnApbActorChangesItsActionsWithinBounds) {
  sim::BatchSim probe = Probe();
  nn::ApbPolicyConfig c;
  c.obs_dim = probe.obs_dim();
  c.act_dim = probe.act_dim();
  c.hidden = {8};
  auto make = [&](double noise) {
    auto p = std::make_unique<nn::ApbPolicy>(c);
    Rng init(3);
    p->InitBackboneFanIn(init);
    p->InitAdaptersFanIn(0, init);
    return ApbCollectActor(std::move(p), noise);
  };
  ApbCollectActor plain = make(0.0), noisy = make(0.5);
  nn::RowMatrix obs = nn::RowMatrix::Random(6, c.obs_dim);
  nn::RowMatrix a(6, c.act_dim), b(6, c.act_dim);
  std::vector<Rng> rngs;
  for (int e = 0; e < 6; ++e) rngs.emplace_back(1, e);
  plain.Act(nn::View(obs), rngs, nn::View(a));
  noisy.Act(nn::View(obs), rngs, nn::View(b));
  EXPECT_NE(a, b);
  EXPECT_LE(b.cwiseAbs().maxCoeff(), 1.0f);
  EXPECT_NE(ErrorOf([&] { make(-1.0); }).find("--noise"), std::string::npos);
}

TEST(CollectActorTest, WrongLearnerFileKindOrFlagIsRefusedByName) {
  const std::string sac = Path("sac_policy3.h5");
  SacWithFile(sac);
  std::string e = ErrorOf([&] { LoadCollectActor(sac, {.learner = 3}); });
  EXPECT_NE(e.find("--learner 3"), std::string::npos) << e;
  EXPECT_NE(e.find(sac), std::string::npos) << e;
  e = ErrorOf([&] { LoadCollectActor(sac, {.noise = 0.1}); });
  EXPECT_NE(e.find("--noise"), std::string::npos) << e;
  // an APB/TD3 actor's file is not a SAC policy, and --deterministic does not apply to it
  nn::ApbPolicyConfig c;
  c.obs_dim = 4;
  c.act_dim = 2;
  c.hidden = {8};
  const std::string apb = Path("apb_policy.h5");
  SavePolicy(apb, nn::ApbPolicy(c), {c, "point-reach", {0.0}});
  e = ErrorOf([&] { SacCollectActor(apb, 0, true); });
  EXPECT_NE(e.find(apb), std::string::npos) << e;
  EXPECT_NE(e.find("policy_kind"), std::string::npos) << e;
  e = ErrorOf([&] { LoadCollectActor(apb, {.deterministic = true}); });
  EXPECT_NE(e.find("--deterministic"), std::string::npos) << e;
  e = ErrorOf([&] { LoadCollectActor(apb, {.learner = 1}); });
  EXPECT_NE(e.find("--learner 1"), std::string::npos) << e;
  // another learner's kind
  SaveLearnerPolicy(Path("vpg.h5"), nn::ParamSet(), {"vpg-gaussian", 1, 4, 2, {8}, "x", {0.0}});
  e = ErrorOf([&] { SacCollectActor(Path("vpg.h5"), 0, true); });
  EXPECT_NE(e.find("'vpg-gaussian'"), std::string::npos) << e;
  // sizes a file cannot hold are refused before anything is allocated
  SaveLearnerPolicy(Path("big.h5"), nn::ParamSet(),
                    {"sac-tanh-gaussian", 2, 4, 2, {4000, 4000}, "point-reach", {0.0, 1.0}});
  e = ErrorOf([&] { SacCollectActor(Path("big.h5"), 0, true); });
  EXPECT_NE(e.find("more than the file's"), std::string::npos) << e;
  SaveLearnerPolicy(Path("params.h5"), nn::ParamSet(),
                    {"sac-tanh-gaussian", 2, 4, 2, {8}, "point-reach", {0.0}});
  e = ErrorOf([&] { SacCollectActor(Path("params.h5"), 0, true); });
  EXPECT_NE(e.find("task_params"), std::string::npos) << e;
}

}  // namespace
}  // namespace apb::rl
