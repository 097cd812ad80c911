// BatchSim: determinism across thread counts and reruns, bad input, blow-up handling.
#include "sim/batch_sim.h"

#include <cmath>
#include <cstring>
#include <functional>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/expect_error.h"
#include "sim/registry.h"

namespace apb::sim {
namespace {

// Everything a run produces, for bitwise comparison.
struct Trace {
  std::vector<float> obs, rewards, final_obs;
  std::vector<uint8_t> done;
  bool operator==(const Trace&) const = default;
};

Trace RunTrace(const std::string& family, int num_threads, int steps, uint64_t seed) {
  Rng task_rng(11);
  const auto params = GetFamily(family).SampleTrainParams(6, task_rng);
  BatchSim sim({.family = family, .params = params, .seed = seed, .num_threads = num_threads});
  Rng act_rng(99);
  std::vector<float> a(params.size() * sim.act_dim());
  Trace t;
  for (int s = 0; s < steps; ++s) {
    for (float& x : a) x = static_cast<float>(act_rng.Uniform(-1, 1));
    sim.Step(a, static_cast<int>(params.size()), sim.act_dim());
    t.obs.insert(t.obs.end(), sim.obs().begin(), sim.obs().end());
    t.rewards.insert(t.rewards.end(), sim.rewards().begin(), sim.rewards().end());
    for (size_t i = 0; i < params.size(); ++i) {
      const bool done = sim.terminated()[i] || sim.truncated()[i];
      t.done.push_back(sim.terminated()[i] | (sim.truncated()[i] << 1));
      if (done)
        t.final_obs.insert(t.final_obs.end(), sim.final_obs().begin() + i * sim.obs_dim(),
                           sim.final_obs().begin() + (i + 1) * sim.obs_dim());
    }
  }
  return t;
}

TEST(DeterminismTest, SameAcrossThreadCountsAndReruns) {
  for (const char* family : {"cheetah-vel", "ant-dir", "hopper-rand-params"}) {
    const Trace one = RunTrace(family, 1, 60, 5);
    const Trace two = RunTrace(family, 2, 60, 5);
    const Trace again = RunTrace(family, 2, 60, 5);
    EXPECT_TRUE(one == two) << family;
    EXPECT_TRUE(two == again) << family;
    EXPECT_FALSE(one == RunTrace(family, 2, 60, 6)) << family << ": seed must matter";
  }
}

TEST(DeterminismTest, ResetStreamsDifferPerEnvironment) {
  BatchSim sim({.family = "cheetah-vel", .params = {1, 1, 1}, .seed = 3});
  EXPECT_NE(sim.obs()[0], sim.obs()[sim.obs_dim()]);
  EXPECT_NE(sim.obs()[sim.obs_dim()], sim.obs()[2 * sim.obs_dim()]);
}

using apb::testing::ExpectErrorMentions;

TEST(BadInputTest, WrongShapeNaNAndInfActionsAreRejectedBeforeStepping) {
  BatchSim sim({.family = "cheetah-vel", .params = {1.0, 2.0}, .seed = 1});
  const std::vector<float> obs_before(sim.obs().begin(), sim.obs().end());
  std::vector<float> a(12, 0.0f);
  ExpectErrorMentions([&] { sim.Step(a, 3, 4); }, "expected 2 x 6");
  ExpectErrorMentions([&] { sim.Step({a.data(), 11}, 2, 6); }, "expected 2 x 6");
  a[7] = NAN;
  ExpectErrorMentions([&] { sim.Step(a, 2, 6); }, "env 1, dimension 1");
  a[7] = INFINITY;
  ExpectErrorMentions([&] { sim.Step(a, 2, 6); }, "not finite");
  EXPECT_EQ(obs_before, std::vector<float>(sim.obs().begin(), sim.obs().end()));
}

TEST(BadInputTest, UnknownFamilyMissingModelAndBadParameters) {
  ExpectErrorMentions([] { BatchSim({.family = "ant-fly", .params = {0}}); }, "ant-goal");
  ExpectErrorMentions([] { BatchSim({.family = "ant-dir", .params = {}}); }, "params");
  ExpectErrorMentions([] { BatchSim({.family = "cheetah-dir", .params = {0.5}}); }, "-1 or +1");
  ExpectErrorMentions([] { BatchSim({.family = "hopper-rand-params", .params = {3.5}}); },
                      "[-3, 3]");
  ExpectErrorMentions([] { BatchSim({.family = "cheetah-vel", .params = {NAN}}); }, "finite");
  ExpectErrorMentions([] { BatchSim({.family = "halfcheetah", .params = {1.0}}); }, "halfcheetah");
  ExpectErrorMentions(
      [] { BatchSim({.family = "cheetah-vel", .params = {1}, .model_path = "/no/such.xml"}); },
      "/no/such.xml");
  ExpectErrorMentions([] { BatchSim({.family = "cheetah-vel", .params = {1}, .num_threads = -2}); },
                      "num_threads");
}

TEST(InstabilityTest, BlowUpIsCountedResetAndReported) {
  BatchSim sim({.family = "hopper-rand-params", .params = {0.0, 0.0}, .seed = 1});
  const std::vector<float> good_obs(sim.obs().begin(), sim.obs().begin() + sim.obs_dim());
  sim.mutable_data(0).qvel[3] = 1e30;  // MuJoCo flags the state as bad inside mj_step
  sim.Step(std::vector<float>(6, 0.0f), 2, 3);
  EXPECT_EQ(sim.instability_resets()[0], 1);
  EXPECT_EQ(sim.instability_resets()[1], 0);
  EXPECT_EQ(sim.total_instability_resets(), 1);
  EXPECT_TRUE(sim.truncated()[0]);
  EXPECT_FALSE(sim.terminated()[0]);
  EXPECT_EQ(sim.rewards()[0], 0.0f);
  for (int k = 0; k < sim.obs_dim(); ++k) EXPECT_EQ(sim.final_obs()[k], good_obs[k]);
  for (float x : sim.obs()) EXPECT_TRUE(std::isfinite(x));
  EXPECT_NEAR(sim.obs()[0], 1.25f, 0.006f);  // env 0 restarted
  EXPECT_FALSE(sim.truncated()[1]);          // env 1 untouched
}

// Random actions from a fixed stream for `steps` steps of an existing batch.
Trace Continue(BatchSim& sim, int steps) {
  Rng act_rng(99);
  std::vector<float> a(sim.num_envs() * sim.act_dim());
  Trace t;
  for (int s = 0; s < steps; ++s) {
    for (float& x : a) x = static_cast<float>(act_rng.Uniform(-1, 1));
    sim.Step(a, sim.num_envs(), sim.act_dim());
    t.obs.insert(t.obs.end(), sim.obs().begin(), sim.obs().end());
    t.rewards.insert(t.rewards.end(), sim.rewards().begin(), sim.rewards().end());
    for (int i = 0; i < sim.num_envs(); ++i)
      t.done.push_back(sim.terminated()[i] | (sim.truncated()[i] << 1));
  }
  return t;
}

// New tasks between meta-iterations: the same as a batch built for them (whose environments
// have reset as often), on any thread count; models follow the parameters.
TEST(SetParamsTest, NewTasksWithoutRebuildingTheBatch) {
  const std::vector<double> first = {-1.0, 0.5, 0.5, 2.0}, second = {1.5, -1.0, 0.2, 1.5};
  auto resampled = [&](int threads, int steps_before) {
    BatchSim sim({.family = "hopper-rand-params", .params = first, .seed = 3,
                  .num_threads = threads});
    Continue(sim, steps_before);
    sim.SetParams(second);
    for (int i = 0; i < 4; ++i) EXPECT_EQ(sim.param(i), second[i]);
    return Continue(sim, 80);
  };
  BatchSim fresh({.family = "hopper-rand-params", .params = second, .seed = 3});
  fresh.Reset();  // the resampled batch has reset once more than a fresh one
  const Trace want = Continue(fresh, 80);
  EXPECT_EQ(resampled(1, 0), want);
  EXPECT_EQ(resampled(2, 0), want);
  EXPECT_EQ(resampled(1, 30), resampled(2, 30));

  BatchSim sim({.family = "hopper-rand-params", .params = first, .seed = 3});
  sim.SetParams(second);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(sim.model(i).body_mass[1], fresh.model(i).body_mass[1]) << i;
    EXPECT_EQ(sim.model(i).dof_damping[3], fresh.model(i).dof_damping[3]) << i;
  }
  EXPECT_EQ(&sim.model(0), &sim.model(3));  // one model per distinct parameter
}

TEST(SetParamsTest, BadParametersChangeNothing) {
  BatchSim sim({.family = "cheetah-vel", .params = {1.0, 2.0}, .seed = 1});
  ExpectErrorMentions([&] { sim.SetParams(std::vector<double>{1.0}); },
                      "1 parameters for 2 environments");
  ExpectErrorMentions([&] { sim.SetParams(std::vector<double>{1.0, NAN}); }, "finite");
  EXPECT_EQ(sim.param(1), 2.0);
}

TEST(NeverTerminateTest, EpisodesRunToTheHorizon) {
  auto terminations = [](bool never) {
    BatchSim sim({.family = "hopper-rand-params", .params = {0.0, 0.0, 0.0}, .seed = 2,
                  .options = {.never_terminate = never}});
    int term = 0, trunc = 0;
    std::vector<float> a(3 * sim.act_dim(), 1.0f);
    for (int s = 0; s < 2 * sim.horizon(); ++s) {
      sim.Step(a, 3, sim.act_dim());
      for (int i = 0; i < 3; ++i) {
        term += sim.terminated()[i];
        trunc += sim.truncated()[i] && sim.instability_resets()[i] == 0;
      }
    }
    return std::make_pair(term, trunc);
  };
  EXPECT_GT(terminations(false).first, 0);  // full torque topples the hopper
  EXPECT_EQ(terminations(true), std::make_pair(0, 6));
}

}  // namespace
}  // namespace apb::sim
