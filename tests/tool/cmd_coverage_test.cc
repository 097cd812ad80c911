// apb coverage on hand-made run directories (issue 18, defect 6): a run adapted on the
// meta-trained backbone is reported; one with any other backbone, and replay states holding a
// NaN (which made every distance "in distribution"), are refused by name.
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/expect_error.h"
#include "common/rng.h"
#include "rl/policy_file.h"
#include "storage/hdf5.h"
#include "storage/state_sample.h"
#include "tool/commands.h"

namespace apb::tool {
namespace {

namespace fs = std::filesystem;

nn::ApbPolicyConfig PointReach(int tasks, bool shared) {
  nn::ApbPolicyConfig c;
  c.num_tasks = tasks;
  c.obs_dim = 4;
  c.act_dim = 2;
  c.hidden = {8};
  c.shared_backbone = shared;
  return c;
}

storage::StateSample States(int64_t tasks, uint64_t seed) {
  storage::StateSample s{tasks, 6, 4, {}};
  Rng rng(seed);
  for (int64_t i = 0; i < tasks * 6 * 4; ++i) s.states.push_back(static_cast<float>(rng.Normal()));
  return s;
}

// META/{backbone.h5, replay_states.h5} of a 2-task meta-training run.
std::string MetaRun(const std::string& dir) {
  fs::create_directories(dir);
  nn::ApbPolicy meta(PointReach(2, true));
  Rng rng(1);
  meta.InitBackboneFanIn(rng);
  for (int k = 0; k < 2; ++k) meta.InitAdaptersFanIn(k, rng);
  rl::SavePolicy(dir + "/backbone.h5", meta, {meta.config(), "point-reach", {0.1, 0.2}});
  storage::WriteStateSample(dir + "/replay_states.h5", States(2, 2));
  return dir;
}

// ADAPTED/{policy.h5, replay_states.h5} of one learner, on `meta`'s backbone or a fresh one.
std::string AdaptedRun(const std::string& dir, const std::string& meta, bool same_backbone) {
  fs::create_directories(dir);
  nn::ApbPolicy adapted(PointReach(1, false));
  Rng rng(3);
  adapted.InitBackboneFanIn(rng);
  adapted.InitAdaptersScaledNormal(0, 0.1f, rng);
  if (same_backbone) rl::LoadBackboneInto(meta + "/backbone.h5", 0, &adapted);
  rl::SavePolicy(dir + "/policy.h5", adapted, {adapted.config(), "point-reach", {4.0}});
  storage::WriteStateSample(dir + "/replay_states.h5", States(1, 4));
  return dir;
}

void Coverage(const std::string& meta, const std::string& adapted) {
  CLI::App app;
  RegisterCoverage(app);
  // apb coverage --backbone META --adapted ADAPTED --no-plot, reversed: CLI11 parses from the back
  std::vector<std::string> args = {"--no-plot", adapted, "--adapted", meta, "--backbone",
                                   "coverage"};
  app.parse(args);
}

TEST(CoverageCommandTest, OnlyARunAdaptedOnTheMetaBackboneIsReported) {
  const std::string root = ::testing::TempDir() + "/apb_coverage_cmd";
  fs::remove_all(root);
  const std::string meta = MetaRun(root + "/meta");
  const std::string good = AdaptedRun(root + "/adapted", meta, true);
  Coverage(meta, good);
  EXPECT_TRUE(fs::exists(good + "/coverage.csv"));
  const std::string other = AdaptedRun(root + "/scratch", meta, false);
  testing::ExpectErrorMentions([&] { Coverage(meta, other); },
                               "was not adapted on the backbone of " + meta + "/backbone.h5");
  storage::StateSample nan = States(1, 4);
  nan.states[9] = std::nanf("");
  {  // a NaN the writer would refuse, stored by hand with a valid CRC
    h5::File f = h5::File::Create(good + "/replay_states.h5");
    f.Write<float>("states", nan.states, {1, 6, 4});
    f.Close();
  }
  testing::ExpectErrorMentions([&] { Coverage(meta, good); }, "task 0, state 2");
}

}  // namespace
}  // namespace apb::tool
