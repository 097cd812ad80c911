#include "rl/algos/meta_dt_rollout.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <numeric>
#include <vector>

#include "../nn/test_util.h"

namespace apb::rl {
namespace {

// A randomly initialised world model and transformer for point-reach's widths.
struct Models {
  nn::ParamSet wm_params, dt_params;
  MetaDtWorldModel wm;
  nn::DecisionTransformer dt;
  std::vector<float> mean, std;
  static MetaDtWorldModelConfig Wm() {
    MetaDtWorldModelConfig c;
    c.embed = 4;
    c.hidden = 8;
    c.context_dim = 3;
    c.context_horizon = 2;
    return c;
  }
  static nn::DecisionTransformerConfig Dt(int64_t ds, int64_t da) {
    nn::DecisionTransformerConfig c;
    c.state_dim = ds;
    c.act_dim = da;
    c.context_dim = 3;
    c.horizon = 4;
    c.prompt_length = 2;
    c.max_timestep = 30;
    c.transformer = {16, 1, 32, 0.1f};
    return c;
  }
  Models(int64_t ds, int64_t da)
      : wm(wm_params, "world_model", Wm(), ds, da, wm_params.AddGroup("wm")),
        dt(dt_params, "dt", Dt(ds, da), dt_params.AddGroup("dt")),
        mean(ds, 0.1f),
        std(ds, 2.0f) {
    wm_params.Allocate();
    dt_params.Allocate();
    Rng rng(3);
    wm.Init(rng);
    dt.Init(rng);
  }
};

MetaDtTestResult RunOnce(int threads, uint64_t seed,
                         const storage::Dataset* prompt_data = nullptr) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
  sim::BatchSim sim({.family = "point-reach", .params = {1.0}, .seed = 5});
  Models m(sim.obs_dim(), sim.act_dim());
  MetaDtTestConfig config;
  config.episodes = 3;
  config.horizon = 12;
  config.target_return = -5;
  config.return_scale = 10;
  config.max_timestep = 30;
  config.seed = seed;
  config.prompt_data = prompt_data;
  return RunMetaDtTest(m.dt, m.wm, m.mean, m.std, config, sim);
}

TEST(MetaDtTestStage, EpisodesAreRecordedAndTheirReturnsAreTheirRewards) {
  const MetaDtTestResult r = RunOnce(2, 1);
  ASSERT_EQ(r.returns.size(), 3u);
  ASSERT_EQ(r.history.episode_starts.size(), 3u);
  const int64_t n = r.history.size();
  for (size_t e = 0; e < 3; ++e) {
    const int64_t begin = r.history.episode_starts[e];
    const int64_t end = e + 1 < 3 ? r.history.episode_starts[e + 1] : n;
    EXPECT_GE(end - begin, 1);
    EXPECT_LE(end - begin, 12);
    const double sum = std::accumulate(r.history.rewards.begin() + begin,
                                       r.history.rewards.begin() + end, 0.0);
    EXPECT_NEAR(r.returns[e], sum, 1e-4);
  }
  // the actions are the transformer's tanh outputs
  for (float a : r.history.actions) EXPECT_LE(std::abs(a), 1.0f);
  // consecutive steps chain: s' of one step is s of the next within an episode
  const int64_t ds = r.history.info.obs_dim;
  EXPECT_EQ(r.history.next_observations[0 * ds], r.history.observations[1 * ds]);
}

TEST(MetaDtTestStage, SameBitsOnOneAndTwoThreadsAndPromptDrawsFollowTheSeed) {
  const MetaDtTestResult a = RunOnce(1, 1), b = RunOnce(2, 1), c = RunOnce(2, 2);
  EXPECT_EQ(a.returns, b.returns);
  EXPECT_TRUE(nn::testing::BitEqual(a.history.actions, b.history.actions));
  // episode 0 is zero-shot: no prompt, so another prompt seed changes nothing there
  const int64_t first = a.history.episode_starts[1] * a.history.info.act_dim;
  EXPECT_TRUE(std::equal(a.history.actions.begin(), a.history.actions.begin() + first,
                         c.history.actions.begin()));
  EXPECT_NE(a.history.actions, c.history.actions);  // the prompted episodes differ
}

TEST(MetaDtTestStage, APromptDatasetPromptsEveryEpisodeTheFirstIncluded) {
  const MetaDtTestResult own = RunOnce(2, 1);
  const storage::Dataset& data = own.history;  // some other episodes of the task's widths
  const MetaDtTestResult a = RunOnce(1, 1, &data), b = RunOnce(2, 1, &data);
  EXPECT_TRUE(nn::testing::BitEqual(a.history.actions, b.history.actions));
  const auto first = [](const MetaDtTestResult& r) {
    const int64_t n = r.history.episode_starts[1] * r.history.info.act_dim;
    return std::vector<float>(r.history.actions.begin(), r.history.actions.begin() + n);
  };
  EXPECT_NE(first(a), first(own));  // episode 0 is prompted, not zero-shot
}

// The first action of the zero-shot episode, by hand: z from an all-zero window, one real
// step (left-padded) with the target return over the scale, timestep 0, the normalised state.
TEST(MetaDtTestStage, FirstActionIsTheTransformersOnTheHandBuiltFirstStep) {
  const MetaDtTestResult r = RunOnce(2, 1);
  sim::BatchSim sim({.family = "point-reach", .params = {1.0}, .seed = 5});
  Models m(sim.obs_dim(), sim.act_dim());
  sim.Reset();
  const int64_t ds = sim.obs_dim(), da = sim.act_dim();
  ContextWindows w;
  w.states.setZero(2, ds);
  w.actions.setZero(2, da);
  w.rewards.setZero(2, 1);
  WorldModelCache wc = m.wm.MakeCache(1);
  m.wm.Encode(w, 1, wc);
  DtBatch seg;
  seg.Resize(1, 4, ds, 3, da);
  for (int64_t c = 0; c < ds; ++c) seg.states(3, c) = (sim.obs()[c] - 0.1f) / 2.0f;
  for (int64_t c = 0; c < 3; ++c) seg.contexts(3, c) = m.wm.Z(wc).Row(0)[c];
  seg.returns_to_go(3, 0) = -5.0f / 10.0f;
  seg.mask[3] = 1;
  nn::DtCache cache = m.dt.MakeCache(1);
  m.dt.Forward(seg.View(), nullptr, false, 0, cache);
  for (int64_t c = 0; c < da; ++c) EXPECT_EQ(r.history.actions[c], m.dt.Actions(cache).Row(3)[c]);
  EXPECT_EQ(r.history.observations[0], sim.obs()[0]);
}

}  // namespace
}  // namespace apb::rl
