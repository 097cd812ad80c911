// Off-policy loop checkpoints (TD3 learner): a run killed after a checkpoint and resumed from it ends
// bit-identical to the run that was never interrupted (networks, targets, Adam moments,
// replay buffers, curve), for both exploration protocols, the block schedule with resets, a
// shared backbone and a contact-rich family; bad checkpoints are refused with clear errors.
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/expect_error.h"
#include "rl/algos/td3_learner.h"

namespace apb::rl {
namespace {

struct Killed {};

// Everything a finished run leaves behind, for bitwise comparison.
struct Outcome {
  std::vector<int64_t> curve_steps;
  std::vector<double> curve_returns;
  std::vector<float> actor, actor_target, critic, critic_target, actor_m, critic_v;
  std::vector<float> replay_obs, replay_reward;
  std::vector<int64_t> episodes;
  std::vector<double> sigma;  // of the parameter noise, where used
  int64_t updates = 0;
  bool operator==(const Outcome&) const = default;
};

std::vector<float> Values(const nn::ParamSet& p) { return {p.values().begin(), p.values().end()}; }

Outcome OutcomeOf(OffPolicyLoop& t) {
  Outcome o;
  Td3Learner& l = t.learner_as<Td3Learner>();
  for (const EvalPoint& p : t.curve()) {
    o.curve_steps.push_back(p.step);
    o.curve_returns.insert(o.curve_returns.end(), p.returns.begin(), p.returns.end());
  }
  o.actor = Values(l.td3().actor().params());
  o.actor_target = Values(l.td3().actor_target().params());
  o.critic = Values(l.td3().critic().params());
  o.critic_target = Values(l.td3().critic_target().params());
  o.actor_m = {l.td3().actor_adam().m().begin(), l.td3().actor_adam().m().end()};
  o.critic_v = {l.td3().critic_adam().v().begin(), l.td3().critic_adam().v().end()};
  for (int k = 0; k < t.replay().num_tasks(); ++k) {
    const ReplayBuffer& b = t.replay().task(k);
    o.replay_obs.insert(o.replay_obs.end(), b.obs().begin(), b.obs().end());
    o.replay_reward.insert(o.replay_reward.end(), b.reward().begin(), b.reward().end());
    o.episodes.push_back(t.episodes(k));
    if (l.param_noise()) o.sigma.push_back(l.param_noise()->sigma(k));
  }
  o.updates = l.td3().num_updates();
  return o;
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          (name + "-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".h5"))
      .string();
}

// A run description whose identity is the description itself.
RunDescription Described(const std::string& d) { return {d, d}; }

// Runs `config` with a checkpoint every `every` steps, kills it at `kill_at`, resumes a fresh
// trainer from the last checkpoint and returns how the resumed run ends.
Outcome KillAndResume(const Td3RunConfig& config, int64_t every, int64_t kill_at,
                      const std::string& path) {
  {
    const auto doomed = MakeTd3Loop(config);
    doomed->set_checkpoint_hook(every, [&] { doomed->SaveCheckpoint(path, Described("run")); });
    EXPECT_THROW(doomed->Run(
                     [&](const RunProgress& p) {
                       if (p.step >= kill_at) throw Killed{};
                     },
                     {}, /*progress_seconds=*/0.0),
                 Killed);
  }
  const auto resumed = MakeTd3Loop(config);
  resumed->LoadCheckpoint(path, Described("run"));
  EXPECT_EQ(resumed->step(), kill_at / every * every);
  resumed->Run(nullptr);
  std::filesystem::remove(path);
  return OutcomeOf(*resumed);
}

Outcome Uninterrupted(const Td3RunConfig& config) {
  const auto t = MakeTd3Loop(config);
  t->Run(nullptr);
  return OutcomeOf(*t);
}

Td3RunConfig PointReach() {
  Td3RunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.5, 2.0};
  r.loop.steps = 600;
  r.loop.start_steps = 150;
  r.loop.eval_every = 200;
  r.loop.eval_episodes = 2;
  r.loop.buffer_size = 250;  // the rings wrap before the kill
  r.loop.seed = 4;
  r.loop.num_threads = 2;
  r.learner.td3.hidden = {16, 16};
  r.learner.td3.batch_size = 16;
  return r;
}

TEST(CheckpointTest, ActionNoiseRunResumesBitIdentically) {
  const Td3RunConfig r = PointReach();
  EXPECT_EQ(KillAndResume(r, 100, 370, TempPath("action")), Uninterrupted(r));
}

TEST(CheckpointTest, ParamNoiseBlocksAndResetsResumeBitIdentically) {
  Td3RunConfig r = PointReach();
  r.learner.explore = "param";
  r.learner.param_noise.sigma = 0.05;
  r.learner.param_noise.adaptive = true;
  r.learner.param_noise.adapt_every = 10;
  r.learner.reset.every_episodes = 3;
  r.loop.block_episodes = 2;  // 50-step episodes: blocks of 100 steps, then 40 updates
  r.loop.block_updates = 40;
  // killed mid-block: the resumed run must finish that block exactly as the original did
  EXPECT_EQ(KillAndResume(r, 130, 440, TempPath("param")), Uninterrupted(r));
}

TEST(CheckpointTest, SharedBackboneOnAContactRichFamilyResumesBitIdentically) {
  Td3RunConfig r;
  r.loop.family = "ant-dir";
  r.loop.params = {0.3, 2.5, 4.0};
  r.loop.steps = 160;
  r.loop.start_steps = 60;
  r.loop.eval_every = 80;
  r.loop.eval_episodes = 1;
  r.loop.buffer_size = 1000;
  r.loop.seed = 9;
  r.loop.num_threads = 2;
  r.learner.td3.shared_backbone = true;
  r.learner.td3.hidden = {16, 16};
  r.learner.td3.batch_size = 8;
  EXPECT_EQ(KillAndResume(r, 50, 120, TempPath("ant")), Uninterrupted(r));
}

TEST(CheckpointTest, AFinishedRunExtendedToALargerBudgetEqualsTheLongerRun) {
  Td3RunConfig shorter = PointReach();
  shorter.loop.steps = 400;  // a multiple of eval_every: no extra final evaluation
  const std::string path = TempPath("extend");
  {
    const auto t = MakeTd3Loop(shorter);
    // only the end state
    t->set_checkpoint_hook(1000, [&] { t->SaveCheckpoint(path, Described("run")); });
    t->Run(nullptr);
  }
  const Td3RunConfig longer = PointReach();
  const auto extended = MakeTd3Loop(longer);
  extended->LoadCheckpoint(path, Described("run"));
  EXPECT_EQ(extended->step(), 400);
  extended->Run(nullptr);
  EXPECT_EQ(OutcomeOf(*extended), Uninterrupted(longer));

  // the budget can grow, not shrink below the checkpoint
  Td3RunConfig tiny = PointReach();
  tiny.loop.steps = 300;
  testing::ExpectErrorMentions(
      [&] { MakeTd3Loop(tiny)->LoadCheckpoint(path, Described("run")); },
      "the checkpoint is at step 400, past this run's budget of 300");
  // the identity decides what must match, not the description
  MakeTd3Loop(longer)->LoadCheckpoint(path, {"run, other budget", "run"});
  std::filesystem::remove(path);
}

TEST(CheckpointTest, RefusesAnotherRunAMissingFileAndCorruptData) {
  const Td3RunConfig r = PointReach();
  const std::string path = TempPath("bad");
  const RunDescription run = Described("steps = 600\nseed = 4\n");
  MakeTd3Loop(r)->SaveCheckpoint(path, run);
  const auto other = MakeTd3Loop(r);
  testing::ExpectErrorMentions(
      [&] { other->LoadCheckpoint(path, Described("steps = 600\nseed = 5\n")); },
      "'seed = 4' in the checkpoint, 'seed = 5' now");
  testing::ExpectErrorMentions([&] { other->LoadCheckpoint(path + ".none", run); },
                               path + ".none not found");
  Td3RunConfig three = r;
  three.loop.params = {0.5, 2.0, 1.0};
  testing::ExpectErrorMentions([&] { MakeTd3Loop(three)->LoadCheckpoint(path, run); }, path);

  // a crash in the middle of writing the next checkpoint leaves this one loadable
  { std::ofstream(path + ".tmp") << "half a file"; }
  MakeTd3Loop(r)->LoadCheckpoint(path, run);

  // overwritten blocks in the body of the file fail a checksum or a format check (one block
  // could land in unused space; four cannot all miss the simulator and network data)
  const auto size = std::filesystem::file_size(path);
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    const std::string junk(4096, '\x5a');
    for (int tenth : {3, 5, 7, 9}) {
      f.seekp(static_cast<std::streamoff>(size * tenth / 10));
      f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
    }
  }
  testing::ExpectErrorMentions([&] { MakeTd3Loop(r)->LoadCheckpoint(path, run); }, path);
  std::filesystem::remove(path);
  std::filesystem::remove(path + ".tmp");
}

}  // namespace
}  // namespace apb::rl
