// Every bundled Meta-DT preset (data/presets/meta_dt/*.toml) reads with no unknown key and
// validates, stages 1-2 ([meta_dt]) and stage 0 ([collect]) alike, and the experiment presets
// keep the reference's shared settings (baselines.md §7.1-7.2): a world model of 16-wide z over
// 4 transitions, a 3-layer 128-wide transformer; per task a 2 x 128 SAC with alpha 0.2 for
// 500 000 steps, a checkpoint every 4 000, 100 episodes of the family's 200 steps.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "rl/algos/meta_dt.h"
#include "rl/algos/meta_dt_data.h"
#include "sim/batch_sim.h"
#include "sim/registry.h"
#include "sim/model.h"
#include "tool/preset.h"

namespace apb::tool {
namespace {

TEST(MetaDtPresetTest, EveryBundledPresetValidates) {
  int count = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(sim::DataDir() + "/presets/meta_dt")) {
    if (entry.path().extension() != ".toml") continue;
    ++count;
    Preset preset = Preset::Load(entry.path().string());
    EXPECT_TRUE(preset.HasSection("meta_dt")) << entry.path();
    rl::MetaDtRunConfig c;
    ApplyPreset(preset, &c, "meta_dt");
    rl::MetaDtDataConfig d;
    ApplyPreset(preset, &d, "collect");
    EXPECT_NO_THROW(preset.CheckAllKeysUsed()) << entry.path();
    EXPECT_NO_THROW(ValidateFields(c, "preset")) << entry.path();
    EXPECT_NO_THROW(ValidateFields(d, "preset")) << entry.path();
    EXPECT_GT(d.reduced_sac_steps, 0) << entry.path();
    EXPECT_LT(d.reduced_sac_steps, d.sac_steps) << entry.path();
    EXPECT_TRUE(c.world_model_updates > 0 || c.world_model_epochs > 0) << entry.path();
    // the experiments' presets follow the reference; test presets and the two-goal learning
    // check on point-reach do not
    const std::string stem = entry.path().stem().string();
    if (stem.starts_with("test-") || stem.starts_with("point-reach")) continue;
    EXPECT_EQ(d.family, entry.path().stem().string());
    EXPECT_EQ(d.sac_steps, 500000) << entry.path();
    EXPECT_EQ(d.checkpoint_every, 4000) << entry.path();
    EXPECT_EQ(d.episodes, 100) << entry.path();
    EXPECT_EQ(d.horizon, 200) << entry.path();
    EXPECT_EQ(d.horizon, sim::BatchSim({.family = d.family,
                                         .params = {sim::GetFamily(d.family).OodParams()[0]}})
                               .horizon())
        << entry.path();
    EXPECT_EQ(d.sac.hidden, (std::vector<int64_t>{128, 128})) << entry.path();
    EXPECT_FALSE(d.sac.learn_alpha) << entry.path();
    EXPECT_EQ(d.sac.init_alpha, 0.2) << entry.path();
    EXPECT_EQ(d.params.empty() ? d.tasks : static_cast<int>(d.params.size()),
              d.family == "cheetah-dir" ? 2 : 45)
        << entry.path();
    EXPECT_EQ(c.world_model.context_dim, 16) << entry.path();
    EXPECT_EQ(c.world_model.context_horizon, 4) << entry.path();
    EXPECT_EQ(c.transformer.dim, 128) << entry.path();
    EXPECT_EQ(c.transformer.layers, 3) << entry.path();
    EXPECT_EQ(c.transformer.max_timestep, 200) << entry.path();
    const bool state = entry.path().stem().string().find("rand-params") != std::string::npos;
    EXPECT_EQ(c.world_model.decode_state, state) << entry.path();
    EXPECT_EQ(c.transformer.horizon, state ? 8 : 20) << entry.path();
  }
  EXPECT_EQ(count, 9);  // six experiments, test-point-reach, test-cheetah-vel, point-reach-two-goals
}

}  // namespace
}  // namespace apb::tool
