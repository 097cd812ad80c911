// Every bundled Meta-DT preset (data/presets/meta_dt/*.toml) reads with no unknown key and
// validates, and the experiment presets keep the reference's shared settings (baselines.md
// §7.2): a world model of 16-wide z over 4 transitions, a 3-layer 128-wide transformer.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "rl/algos/meta_dt.h"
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
    EXPECT_NO_THROW(preset.CheckAllKeysUsed()) << entry.path();
    EXPECT_NO_THROW(ValidateFields(c, "preset")) << entry.path();
    EXPECT_TRUE(c.world_model_updates > 0 || c.world_model_epochs > 0) << entry.path();
    if (entry.path().stem().string().starts_with("test-")) continue;
    EXPECT_EQ(c.world_model.context_dim, 16) << entry.path();
    EXPECT_EQ(c.world_model.context_horizon, 4) << entry.path();
    EXPECT_EQ(c.transformer.dim, 128) << entry.path();
    EXPECT_EQ(c.transformer.layers, 3) << entry.path();
    EXPECT_EQ(c.transformer.max_timestep, 200) << entry.path();
    const bool state = entry.path().stem().string().find("rand-params") != std::string::npos;
    EXPECT_EQ(c.world_model.decode_state, state) << entry.path();
    EXPECT_EQ(c.transformer.horizon, state ? 8 : 20) << entry.path();
  }
  EXPECT_EQ(count, 7);
}

}  // namespace
}  // namespace apb::tool
