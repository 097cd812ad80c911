// Every bundled MAML-family preset (data/presets/maml/*.toml) reads, with no unknown key, for
// each of its three variants, and gives a budget of whole meta-iterations; the same-size rule
// (2 x 256 policies) holds outside the repo-default files and the reproduction grid's tiny
// test-* presets.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "rl/algos/maml.h"
#include "sim/model.h"
#include "tool/preset.h"

namespace apb::tool {
namespace {

TEST(MamlPresetTest, EveryBundledPresetValidatesForEveryVariant) {
  int count = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(sim::DataDir() + "/presets/maml")) {
    if (entry.path().extension() != ".toml") continue;
    ++count;
    const std::string stem = entry.path().stem().string();
    const bool same_size_rule = !stem.ends_with("repo-default") && !stem.starts_with("test-");
    for (const std::string variant : {"maml", "anil", "cavia"}) {
      Preset preset = Preset::Load(entry.path().string());
      EXPECT_TRUE(preset.HasSection(variant)) << entry.path() << " " << variant;  // apb maml needs it
      rl::MamlRunConfig c;
      ApplyPreset(preset, &c, variant);
      std::vector<std::string> others;
      for (const char* v : {"maml", "anil", "cavia"})
        if (variant != v) others.push_back(v);
      EXPECT_NO_THROW(preset.CheckAllKeysUsed(others)) << entry.path() << " " << variant;
      EXPECT_NO_THROW(ValidateFields(c, "preset")) << entry.path() << " " << variant;
      EXPECT_EQ(c.loop.steps % (2 * c.loop.rollout_steps), 0) << entry.path() << " " << variant;
      EXPECT_GT(c.meta_batch, 0) << entry.path();
      EXPECT_TRUE(c.loop.resample_tasks) << entry.path();
      if (same_size_rule) {
        EXPECT_EQ(c.learner.hidden, (std::vector<int64_t>{256, 256})) << variant;
      }
    }
  }
  EXPECT_GE(count, 2);
}

TEST(MamlPresetTest, APresetWithoutTheVariantsSectionSaysSo) {
  const Preset preset = Preset::FromString("[anil]\ninner_lr = 0.1\n", "one.toml");
  EXPECT_TRUE(preset.HasSection("anil"));
  EXPECT_FALSE(preset.HasSection("maml"));  // `apb maml --variant maml` refuses it by name
  EXPECT_FALSE(Preset::FromString("maml = 3\n", "two.toml").HasSection("maml"));
}

}  // namespace
}  // namespace apb::tool
