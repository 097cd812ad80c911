// Presets: typed reads, errors that name the file and key, unknown keys rejected, and the
// resolved TD3 config written as TOML reads back to the same config.
#include "tool/preset.h"

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/expect_error.h"
#include <filesystem>

#include "sim/model.h"
#include "sim/registry.h"
#include "rl/algos/td3_learner.h"

namespace apb::tool {
namespace {

using apb::testing::ExpectErrorMentions;

TEST(PresetTest, ReadsTypedValuesAndKeepsAbsentOnes) {
  Preset p = Preset::FromString("steps = 5000\nexpl_noise = 1\n[td3]\nhidden = [64, 32]\n", "t.toml");
  rl::Td3RunConfig c;
  c.loop.family = "ant-dir";
  ApplyPreset(p, &c);
  p.CheckAllKeysUsed();
  EXPECT_EQ(c.loop.steps, 5000);
  EXPECT_DOUBLE_EQ(c.learner.expl_noise, 1.0);  // an integer where a number is expected is fine
  EXPECT_EQ(c.learner.td3.hidden, (std::vector<int64_t>{64, 32}));
  EXPECT_EQ(c.loop.family, "ant-dir");
}

TEST(PresetTest, WrongTypesNameTheFileAndKey) {
  rl::Td3RunConfig c;
  ExpectErrorMentions([&] {
    Preset p = Preset::FromString("steps = 1.5\n", "bad.toml");
    ApplyPreset(p, &c);
  }, "bad.toml: key 'steps': expected an integer");
  ExpectErrorMentions([&] {
    Preset p = Preset::FromString("[td3]\nhidden = [\"wide\"]\n", "bad2.toml");
    ApplyPreset(p, &c);
  }, "key 'td3.hidden'");
  ExpectErrorMentions([&] {
    Preset p = Preset::FromString("[reset]\nevery_episodes = 99999999999\n", "bad3.toml");
    ApplyPreset(p, &c);
  }, "out of range");
}

TEST(PresetTest, UnknownKeysAndSyntaxErrorsAreRejected) {
  rl::Td3RunConfig c;
  Preset p = Preset::FromString("stepz = 10\n[td3]\nbatch = 3\n", "typo.toml");
  ApplyPreset(p, &c);
  ExpectErrorMentions([&] { p.CheckAllKeysUsed(); }, "unknown key(s): stepz, td3.batch");
  ExpectErrorMentions([] { Preset::FromString("steps = = 3\n", "syntax.toml"); },
                      "syntax.toml: line 1");
  ExpectErrorMentions([] { Preset::Load("no-such-preset"); }, "preset not found");
}

TEST(PresetTest, ResolvedConfigRoundTrips) {
  rl::Td3RunConfig c;
  c.loop.family = "cheetah-vel";
  c.loop.params = {-2.0, -2.0};
  c.loop.steps = 123;
  c.learner.explore = "param";
  c.learner.param_noise.sigma = 0.005;
  c.learner.param_noise.adaptive = true;
  c.learner.reset.every_episodes = 15;
  c.learner.reset.init_scale = 0.001;
  c.learner.td3.actor_lr = 1e-4f;
  c.learner.td3.critic_lr = 0.05f;
  c.learner.td3.hidden = {128, 64};
  const std::string text = ConfigToToml(c, "resolved");
  Preset p = Preset::FromString(text, "resolved.toml");
  rl::Td3RunConfig back;
  ApplyPreset(p, &back);
  p.CheckAllKeysUsed();
  EXPECT_EQ(ConfigToToml(back, "resolved"), text);
  EXPECT_EQ(back.learner.td3.actor_lr, c.learner.td3.actor_lr);
  EXPECT_EQ(back.loop.params, c.loop.params);
}

}  // namespace
}  // namespace apb::tool

namespace apb::tool {
namespace {

// Every bundled experiment preset loads, has no stray keys and validates for both commands.
TEST(PresetTest, BundledExperimentPresetsValidate) {
  for (const char* name : {"cheetah-vel", "cheetah-dir", "ant-goal", "ant-dir",
                           "hopper-rand-params", "walker-rand-params"}) {
    Preset preset = Preset::Load(name);
    rl::Td3RunConfig meta, adapt;
    ApplyPreset(preset, &meta, "meta_train");
    ApplyPreset(preset, &adapt, "adapt");
    EXPECT_NO_THROW(preset.CheckAllKeysUsed()) << name;
    EXPECT_NO_THROW(meta.Validate()) << name;
    EXPECT_NO_THROW(adapt.Validate()) << name;
    ASSERT_EQ(adapt.loop.params.size(), 1u) << name;
    EXPECT_NO_THROW(sim::GetFamily(adapt.loop.family).ValidateParam(adapt.loop.params[0])) << name;
    EXPECT_NO_THROW(sim::GetFamily(meta.loop.family)) << name;
    EXPECT_GT(adapt.learner.reset.init_scale, 0.0) << name;
    EXPECT_EQ(adapt.learner.td3.batch_size, 512) << name;
  }
}

// Every file in data/presets (the demo included) loads and validates for both commands.
TEST(PresetTest, EveryBundledPresetValidates) {
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(sim::DataDir() + "/presets")) {
    if (entry.path().extension() != ".toml") continue;
    ++count;
    Preset preset = Preset::Load(entry.path().string());
    rl::Td3RunConfig meta, adapt;
    ApplyPreset(preset, &meta, "meta_train");
    ApplyPreset(preset, &adapt, "adapt");
    EXPECT_NO_THROW(preset.CheckAllKeysUsed()) << entry.path();
    EXPECT_NO_THROW(meta.Validate()) << entry.path();
    EXPECT_NO_THROW(adapt.Validate()) << entry.path();
    EXPECT_EQ(meta.learner.td3.hidden, adapt.learner.td3.hidden) << entry.path() << ": backbone shapes differ";
  }
  EXPECT_GE(count, 7);
}

TEST(PresetTest, AnotherCommandsSectionIsIgnoredButTyposAreNot) {
  Preset p = Preset::FromString("[meta_train]\nsteps = 5\n[adapt]\nsteps = 7\n[adpat]\nx = 1\n",
                                "sections.toml");
  rl::Td3RunConfig c;
  ApplyPreset(p, &c, "meta_train");
  ExpectErrorMentions([&] { p.CheckAllKeysUsed({"adapt"}); }, "unknown key(s): adpat.x");
}

TEST(PresetTest, CommandLineOverridesReplaceAndAddKeysInTheCommandsSection) {
  // over a bundled preset: [adapt] values replaced, a bare word taken as a string
  Preset p = Preset::LoadWithOverrides(
      "cheetah-vel", {"td3.critic_lr=0.05", "explore=action", "params=[1.5, -1.5]"}, "adapt");
  rl::Td3RunConfig c;
  ApplyPreset(p, &c, "adapt");
  p.CheckAllKeysUsed({"meta_train"});
  EXPECT_FLOAT_EQ(c.learner.td3.critic_lr, 0.05f);
  EXPECT_EQ(c.learner.explore, "action");
  EXPECT_EQ(c.loop.params, (std::vector<double>{1.5, -1.5}));
  EXPECT_EQ(c.loop.steps, 50000);  // the preset's own value stays

  // without a preset, sections are created as needed
  Preset q = Preset::LoadWithOverrides("", {"td3.batch_size=64", "steps=123"}, "");
  rl::Td3RunConfig d;
  ApplyPreset(q, &d);
  q.CheckAllKeysUsed();
  EXPECT_EQ(d.learner.td3.batch_size, 64);
  EXPECT_EQ(d.loop.steps, 123);
}

// The field table is the one list: every field the writer emits is read back, values outside
// a field's range fail naming the file and the key, and the identity leaves out exactly the
// fields a resumed run may change.
TEST(PresetTest, FieldTableDrivesReaderWriterRangesAndIdentity) {
  Preset p = Preset::FromString("[param_noise]\nadapt_factor = 1.05\n", "factor.toml");
  rl::Td3RunConfig c;
  ApplyPreset(p, &c);
  p.CheckAllKeysUsed();
  EXPECT_DOUBLE_EQ(c.learner.param_noise.adapt_factor, 1.05);
  EXPECT_NE(ConfigToToml(c, "x").find("adapt_factor = 1.05"), std::string::npos);

  ExpectErrorMentions([] {
    Preset bad = Preset::FromString("[td3]\nhidden = [100000, 100000]\n", "huge.toml");
    rl::Td3RunConfig c;
    ApplyPreset(bad, &c);
  }, "huge.toml: key 'td3.hidden': [100000, 100000] has an element 100000 that must be >= 1 and <= 4096");
  ExpectErrorMentions([] {
    Preset bad = Preset::FromString("expl_noise = inf\n", "inf.toml");
    rl::Td3RunConfig c;
    ApplyPreset(bad, &c);
  }, "inf.toml: key 'expl_noise': inf is not a finite number");
  ExpectErrorMentions([] {
    Preset bad = Preset::LoadWithOverrides("", {"explore=both"}, "");
    rl::Td3RunConfig c;
    ApplyPreset(bad, &c);
  }, "key 'explore': \"both\" must be one of action, param");
  // a config built in code is checked by the same table
  rl::Td3RunConfig zero;
  zero.learner.td3.batch_size = 0;
  ExpectErrorMentions([&] { zero.Validate(); }, "td3.batch_size = 0 must be >= 1");

  rl::Td3RunConfig other = c;
  other.loop.num_threads = 7;
  other.loop.steps = 99;
  EXPECT_EQ(ConfigToToml(c, "h", true), ConfigToToml(other, "h", true));
  EXPECT_NE(ConfigToToml(c, "h"), ConfigToToml(other, "h"));
  other.loop.seed = 12;
  EXPECT_NE(ConfigToToml(c, "h", true), ConfigToToml(other, "h", true));
}

TEST(PresetTest, ADirectoryIsNotAPreset) {
  ExpectErrorMentions([] { Preset::Load(::testing::TempDir()); }, "is a directory, not a regular file");
}

TEST(PresetTest, BadOverridesAreRejectedNamingTheAssignment) {
  ExpectErrorMentions([] { Preset::LoadWithOverrides("", {"steps"}, ""); },
                      "--set 'steps': expected key=value");
  ExpectErrorMentions([] { Preset::LoadWithOverrides("", {"Steps!=3"}, ""); }, "dotted name");
  ExpectErrorMentions([] { Preset::LoadWithOverrides("", {"steps="}, ""); }, "no value");
  ExpectErrorMentions([] { Preset::LoadWithOverrides("", {"steps=3", "steps.x=1"}, ""); },
                      "'steps' is a value, not a section");
  // a typo survives parsing but no command reads it
  Preset p = Preset::LoadWithOverrides("", {"td3.critc_lr=0.05"}, "");
  rl::Td3RunConfig c;
  ApplyPreset(p, &c);
  ExpectErrorMentions([&] { p.CheckAllKeysUsed(); }, "td3.critc_lr");
  // a value of the wrong type
  Preset w = Preset::LoadWithOverrides("", {"steps=many"}, "");
  ExpectErrorMentions([&] { ApplyPreset(w, &c); }, "'steps': expected an integer");
}

}  // namespace
}  // namespace apb::tool
