// BatchSim checkpoints: a simulator restored from a saved state continues exactly as the
// original does, including families whose rewards read positions left by the last substep.
#include <gtest/gtest.h>

#include "common/expect_error.h"
#include "sim/batch_sim.h"
#include "sim/registry.h"

namespace apb::sim {
namespace {

struct Continuation {
  std::vector<float> obs, rewards, final_obs;
  std::vector<uint8_t> done;
  bool operator==(const Continuation&) const = default;
};

std::vector<float> Actions(Rng& rng, const BatchSim& sim) {
  std::vector<float> a(static_cast<size_t>(sim.num_envs()) * sim.act_dim());
  for (float& x : a) x = static_cast<float>(rng.Uniform(-1, 1));
  return a;
}

Continuation Continue(BatchSim& sim, Rng actions, int steps) {
  Continuation c;
  for (int s = 0; s < steps; ++s) {
    sim.Step(Actions(actions, sim), sim.num_envs(), sim.act_dim());
    c.obs.insert(c.obs.end(), sim.obs().begin(), sim.obs().end());
    c.rewards.insert(c.rewards.end(), sim.rewards().begin(), sim.rewards().end());
    c.final_obs.insert(c.final_obs.end(), sim.final_obs().begin(), sim.final_obs().end());
    for (int i = 0; i < sim.num_envs(); ++i)
      c.done.push_back(sim.terminated()[i] | (sim.truncated()[i] << 1));
  }
  return c;
}

class BatchSimStateTest : public ::testing::TestWithParam<const char*> {};

TEST_P(BatchSimStateTest, RestoredSimulatorContinuesBitIdentically) {
  const std::string family = GetParam();
  Rng task_rng(3);
  const BatchSimConfig config{.family = family,
                              .params = GetFamily(family).SampleTrainParams(3, task_rng),
                              .seed = 8,
                              .num_threads = 1};
  BatchSim original(config);
  Rng actions(21);
  Continue(original, actions, 150);  // mid-episode, after contacts have formed
  const BatchSimState saved = original.SaveState();
  const Continuation expected = Continue(original, Rng(77), 120);  // crosses episode ends

  BatchSim restored(config);
  Continue(restored, Rng(5), 40);  // a different history, to be overwritten
  restored.RestoreState(saved);
  EXPECT_EQ(Continue(restored, Rng(77), 120), expected);
}

INSTANTIATE_TEST_SUITE_P(Families, BatchSimStateTest,
                         ::testing::Values("ant-dir", "cheetah-vel", "hopper-rand-params",
                                           "point-reach"));

TEST(BatchSimStateTest, StateOfAnotherSimulatorIsRejectedUnchanged) {
  BatchSim cheetah({.family = "cheetah-vel", .params = {1.0, 2.0}, .seed = 1});
  BatchSim ant({.family = "ant-dir", .params = {0.5, 1.0}, .seed = 1});
  BatchSim three({.family = "cheetah-vel", .params = {1.0, 2.0, 3.0}, .seed = 1});
  const std::vector<float> before(cheetah.obs().begin(), cheetah.obs().end());
  testing::ExpectErrorMentions([&] { cheetah.RestoreState(ant.SaveState()); },
                               "size of the MuJoCo state");
  testing::ExpectErrorMentions([&] { cheetah.RestoreState(three.SaveState()); },
                               "does not match");
  EXPECT_EQ(std::vector<float>(cheetah.obs().begin(), cheetah.obs().end()), before);
}

}  // namespace
}  // namespace apb::sim
