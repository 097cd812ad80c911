// BatchSim checkpoints: a simulator restored from a saved state continues exactly as the
// original does, in every family (including those whose rewards read positions left by the
// last substep); states of another simulator, edited or random bytes are refused unchanged.
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstring>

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
                         ::testing::ValuesIn([] {
                           static std::vector<std::string> names = FamilyNames();
                           std::vector<const char*> out;
                           for (const std::string& n : names) out.push_back(n.c_str());
                           return out;
                         }()));

// Three ant-dir environments (RK4, joint limits, rewards from xpos).
BatchSimConfig ThreeAnts() {
  Rng task_rng(3);
  return {.family = "ant-dir",
          .params = GetFamily("ant-dir").SampleTrainParams(3, task_rng),
          .seed = 8,
          .num_threads = 1};
}

// What must be restored for ant-dir (RK4, joint limits, rewards from xpos) to continue
// bit-identically: without the solver warm start, or without the last substep's body
// positions, the continuation differs.
TEST(BatchSimStateTest, TheWarmStartAndTheBodyPositionsAreBothNeeded) {
  const BatchSimConfig config = ThreeAnts();
  BatchSim original(config);
  Continue(original, Rng(21), 150);
  const BatchSimState saved = original.SaveState();
  const Continuation expected = Continue(original, Rng(77), 120);
  const mjModel& m = original.model(0);
  // byte offsets in each environment's state (batch_sim_state.cc): header, time, qpos, qvel,
  // act, ctrl, then the warm start; xpos is the last of the real-valued fields
  const size_t warm = 8 * (8 + 1 + m.nq + m.nv + m.na + m.nu);
  const size_t xpos = saved.data_bytes - 16 * mjNWARNING - 8 * 3 * m.nbody;
  // the warm start mj_forward leaves at the restored state (what a restore without
  // rewriting it would keep), and zero body positions (a restore that recomputes none)
  BatchSimState fresh_warm = saved, zero_xpos = saved;
  BatchSim probe(config);
  probe.RestoreState(saved);
  for (int e = 0; e < 3; ++e) {
    mjData* d = mj_makeData(&m);
    mj_copyData(d, &m, &probe.data(e));
    mj_forward(&probe.model(e), d);
    std::memcpy(fresh_warm.data.data() + e * saved.data_bytes + warm, d->qacc_warmstart, 8 * m.nv);
    mj_deleteData(d);
    std::memset(zero_xpos.data.data() + e * saved.data_bytes + xpos, 0, 8 * 3 * m.nbody);
  }
  for (const BatchSimState* s : {&fresh_warm, &zero_xpos}) {
    BatchSim restored(config);
    restored.RestoreState(*s);
    EXPECT_NE(Continue(restored, Rng(77), 120), expected) << (s == &zero_xpos ? "xpos" : "warm start");
  }
  BatchSim restored(config);
  restored.RestoreState(saved);
  EXPECT_EQ(Continue(restored, Rng(77), 120), expected);
}

// Checkpoints of earlier apb versions saved each mjData's info header (from pstack to buffer)
// and main buffer raw; they still resume bit-identically, read field by field.
TEST(BatchSimStateTest, RawStatesOfEarlierCheckpointsStillResumeBitIdentically) {
  const BatchSimConfig config = ThreeAnts();
  BatchSim original(config);
  Continue(original, Rng(21), 150);
  BatchSimState raw = original.SaveState();  // then its MuJoCo part as the old format had it
  const size_t begin = offsetof(mjData, pstack), header = offsetof(mjData, buffer) - begin;
  raw.data_bytes = static_cast<int64_t>(header) + original.data(0).nbuffer;
  raw.data.assign(3 * raw.data_bytes, 0);
  for (int e = 0; e < 3; ++e) {
    const mjData& d = original.data(e);
    std::memcpy(raw.data.data() + e * raw.data_bytes, reinterpret_cast<const uint8_t*>(&d) + begin,
                header);
    std::memcpy(raw.data.data() + e * raw.data_bytes + header, d.buffer, d.nbuffer);
  }
  const Continuation expected = Continue(original, Rng(77), 120);
  BatchSim restored(config);
  Continue(restored, Rng(5), 40);
  restored.RestoreState(raw);
  EXPECT_EQ(Continue(restored, Rng(77), 120), expected);
}

TEST(BatchSimStateTest, EditedOrRandomStatesAreRefusedUnchanged) {
  BatchSim sim({.family = "cheetah-vel", .params = {1.0, 2.0}, .seed = 1, .num_threads = 1});
  Continue(sim, Rng(9), 20);
  const BatchSimState good = sim.SaveState();
  const std::vector<double> qpos(sim.data(1).qpos, sim.data(1).qpos + sim.model(1).nq);
  auto refused = [&](BatchSimState s, const std::string& why) {
    testing::ExpectErrorMentions([&] { sim.RestoreState(s); }, why);
    EXPECT_EQ(std::vector<double>(sim.data(1).qpos, sim.data(1).qpos + sim.model(1).nq), qpos);
  };
  BatchSimState s = good;
  const double nan = std::nan("");
  std::memcpy(s.data.data() + s.data_bytes + 8 * 9, &nan, 8);  // env 1, a qpos entry
  refused(s, "environment 1: value");
  s = good;
  s.data[8] ^= 1;  // nq in the header of environment 0
  refused(s, "sizes (nq");
  s = good;
  Rng bytes(3);
  for (uint8_t& b : s.data) b = static_cast<uint8_t>(bytes.Below(256));
  refused(s, "not a field-wise MuJoCo state");
  s = good;
  s.episode_steps[0] = -5;
  refused(s, "episode counters out of range");
  sim.RestoreState(good);  // the untouched state still restores
}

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
