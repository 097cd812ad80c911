// Every PEARL preset (data/presets/pearl/*.toml) loads, uses all its keys and validates for
// `apb pearl`, with a training-task count; the twelve experiment presets (not the grid's tiny
// test-* ones) with oyster's SAC.
#include <filesystem>

#include <gtest/gtest.h>

#include "rl/algos/pearl_loop.h"
#include "sim/model.h"
#include "tool/preset.h"

namespace apb::tool {
namespace {

TEST(PearlPresetTest, EveryPearlPresetValidates) {
  int count = 0, experiments = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(sim::DataDir() + "/presets/pearl")) {
    if (entry.path().extension() != ".toml") continue;
    ++count;
    Preset preset = Preset::Load(entry.path().string());
    rl::PearlRunConfig config;
    ApplyPreset(preset, &config);
    int tasks = 0;
    preset.Get("tasks", &tasks);
    EXPECT_NO_THROW(preset.CheckAllKeysUsed()) << entry.path();
    EXPECT_NO_THROW(config.Validate()) << entry.path();
    EXPECT_GE(tasks, 2) << entry.path();
    if (entry.path().stem().string().starts_with("test-")) continue;  // the grid's tiny test
    ++experiments;
    EXPECT_TRUE(config.sac.value_network && !config.sac.learn_alpha) << entry.path();
    EXPECT_EQ(config.sac.reward_scale, 5.0) << entry.path();
    EXPECT_EQ(config.pearl.policy_hidden, (std::vector<int64_t>{256, 256})) << entry.path();
  }
  EXPECT_EQ(experiments, 12);
  EXPECT_GE(count, experiments);
}

}  // namespace
}  // namespace apb::tool
