// Behaviour cloning: the full model recovers a linear expert from its demonstrations; APB-BC
// trains only the adapters on a loaded, frozen backbone; one seed gives one result; bad flags.
#include "rl/algos/bc.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/rng.h"
#include "rl/policy_file.h"
#include "sim/batch_sim.h"
#include "storage/hdf5.h"

namespace apb::rl {
namespace {

// n (s, a) pairs, s ~ U(-1, 1)^3, a = W s with |a| <= 0.9 (inside tanh's range).
storage::Dataset LinearExpertDemos(int64_t n, uint64_t seed) {
  const float w[2][3] = {{0.3f, -0.2f, 0.1f}, {-0.25f, 0.05f, 0.4f}};
  storage::Dataset d;
  d.info = {"point-reach", 0.0, seed, "linear expert", 100, APB_VERSION, 3, 2};
  Rng rng(seed);
  for (int64_t i = 0; i < n; ++i) {
    float s[3];
    for (float& x : s) x = static_cast<float>(rng.Uniform(-1.0, 1.0));
    d.observations.insert(d.observations.end(), s, s + 3);
    for (int j = 0; j < 2; ++j) d.actions.push_back(w[j][0] * s[0] + w[j][1] * s[1] + w[j][2] * s[2]);
  }
  d.next_observations = d.observations;
  d.rewards.assign(n, 0.0f);
  d.terminals.assign(n, 0);
  d.timeouts.assign(n, 0);
  d.episode_starts = {0};
  return d;
}

BcConfig SmallConfig(const std::string& mode) {
  BcConfig c;
  c.mode = mode;
  c.seed = 3;
  c.batch = 256;
  c.updates = 1500;
  c.learning_rate = 3e-3f;
  c.hidden = {32, 32};
  return c;
}

TEST(BcTest, FullModelRecoversALinearExpert) {
  const storage::Dataset train = LinearExpertDemos(4000, 1), test = LinearExpertDemos(1000, 2);
  const BcConfig c = SmallConfig("full");
  auto policy = MakeBcPolicy(c, "point-reach", 3, 2, "");
  const double before = BcLoss(*policy, test);
  const BcResult r = TrainBc(train, c, policy.get());
  const double after = BcLoss(*policy, test);
  EXPECT_LT(after, 2e-3) << "before " << before;
  EXPECT_LT(after, 0.02 * before);
  EXPECT_LT(r.losses.back(), r.losses.front());
}

TEST(BcTest, ApbModeTrainsOnlyTheAdaptersOnTheLoadedBackbone) {
  // the "meta-trained" backbone: a random policy saved as a policy file
  nn::ApbPolicyConfig pc;
  pc.obs_dim = 3;
  pc.act_dim = 2;
  pc.hidden = {32, 32};
  nn::ApbPolicy teacher(pc);
  Rng rng(11);
  teacher.InitBackboneFanIn(rng);
  teacher.InitAdaptersFanIn(0, rng);
  const std::string path = testing::TempDir() + "/bc_backbone.h5";
  SavePolicy(path, teacher, {pc, "point-reach", {0.0}});
  BcConfig c = SmallConfig("apb");
  c.hidden = CheckpointHidden(path, {7});
  ASSERT_EQ(c.hidden, pc.hidden);
  auto policy = MakeBcPolicy(c, "point-reach", 3, 2, path);
  const int bb = policy->backbone_group();
  const auto& g = policy->params().groups()[bb];
  const std::vector<float> loaded(policy->params().values().begin() + g.begin,
                                  policy->params().values().begin() + g.end);
  EXPECT_TRUE(std::equal(loaded.begin(), loaded.end(), teacher.params().values().begin() + g.begin));
  const storage::Dataset demos = LinearExpertDemos(4000, 1);
  const double before = BcLoss(*policy, demos);
  TrainBc(demos, c, policy.get());
  EXPECT_LT(BcLoss(*policy, demos), 0.2 * before);
  EXPECT_TRUE(std::equal(loaded.begin(), loaded.end(), policy->params().values().begin() + g.begin));
}

TEST(BcTest, SameSeedSameParameters) {
  const storage::Dataset demos = LinearExpertDemos(500, 1);
  BcConfig c = SmallConfig("full");
  c.updates = 50;
  auto a = MakeBcPolicy(c, "point-reach", 3, 2, ""), b = MakeBcPolicy(c, "point-reach", 3, 2, "");
  TrainBc(demos, c, a.get());
  TrainBc(demos, c, b.get());
  const auto va = a->params().values(), vb = b->params().values();
  EXPECT_TRUE(std::equal(va.begin(), va.end(), vb.begin()));
}

TEST(BcTest, BadFlagsAreRejected) {
  BcConfig c = SmallConfig("both");
  EXPECT_THROW(MakeBcPolicy(c, "point-reach", 3, 2, ""), Error);
  c.mode = "apb";
  EXPECT_THROW(MakeBcPolicy(c, "point-reach", 3, 2, ""), Error);  // no --backbone
  EXPECT_THROW(MakeBcPolicy(c, "point-reach", 3, 2, "/nonexistent/backbone.h5"), Error);
  // NaN compares false with everything: it used to pass as "per family" (issue 18, defect 10)
  c = SmallConfig("full");
  for (float bad : {std::nanf(""), -1e-3f, INFINITY}) {
    c.learning_rate = bad;
    EXPECT_THROW(c.Validate(), Error) << bad;
  }
  c = SmallConfig("full");
  c.init_scale = std::nanf("");
  EXPECT_THROW(c.Validate(), Error);
  c = SmallConfig("full");
  c.hidden = {100000, 100000};  // would allocate 40 GB
  EXPECT_THROW(c.Validate(), Error);
  c = SmallConfig("full");
  c.batch = 1 << 30;
  EXPECT_THROW(c.Validate(), Error);
  EXPECT_FLOAT_EQ(BcLearningRate("walker-rand-params"), 5e-4f);
  EXPECT_FLOAT_EQ(BcLearningRate("hopper-rand-params"), 1e-4f);
  EXPECT_FLOAT_EQ(BcLearningRate("cheetah-vel"), 1e-3f);
}

TEST(BcTest, EvaluationIsDeterministic) {
  const BcConfig c = SmallConfig("full");
  sim::BatchSim probe({.family = "point-reach", .params = {0.0}, .num_threads = 1});
  auto policy = MakeBcPolicy(c, "point-reach", probe.obs_dim(), probe.act_dim(), "");
  const auto a = EvaluatePolicy(*policy, "point-reach", 0.5, 50, 3, 4, 1);
  const auto b = EvaluatePolicy(*policy, "point-reach", 0.5, 50, 3, 4, 2);
  ASSERT_EQ(a.size(), 3u);
  EXPECT_EQ(a, b);
  EXPECT_THROW(EvaluatePolicy(*policy, "point-reach", 0.5, 51, 3, 4), Error);
}

// Demonstrations of another width than the family's (issue 18, defect 3): refused by name
// before training; evaluation of such a policy used to read past its action buffer.
TEST(BcTest, DemosOfAnotherWidthThanTheFamilyAreRefusedBeforeTraining) {
  sim::BatchSim probe({.family = "point-reach", .params = {0.5}, .num_threads = 1});
  EXPECT_EQ(RequireFamilyDims("point-reach", 0.5, 4, 2, "demos.h5"), probe.horizon());
  try {
    RequireFamilyDims("point-reach", 0.5, 4, 6, "demos.h5");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("demos.h5 has obs_dim 4, act_dim 6"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(RequireFamilyDims("point-reach", 99.0, 4, 2, "demos.h5"), Error);  // bad param
  const BcConfig c = SmallConfig("full");
  auto wide = MakeBcPolicy(c, "point-reach", 4, 6, "");
  EXPECT_THROW(EvaluatePolicy(*wide, "point-reach", 0.5, 10, 2, 1, 1), Error);
}

// policy_hidden went through a bare std::stoll: "abc" ended the tool with an unnamed error.
TEST(BcTest, ABadPolicyHiddenAttributeIsRefusedByName) {
  const std::string path = ::testing::TempDir() + "/bc_hidden.h5";
  for (const char* bad : {"abc", "32,", "0", "100000,100000", "32;32"}) {
    {
      h5::File f = h5::File::Create(path);
      f.WriteAttribute("/", "policy_hidden", std::string(bad));
      f.Close();
    }
    try {
      CheckpointHidden(path, {256, 256});
      ADD_FAILURE() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("policy_hidden"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace apb::rl
