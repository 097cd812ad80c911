// apb meta-train: APB meta-training (Algorithm 1, apb.md §3). n tasks sampled from the family's
// meta-training distribution act in lockstep; each has its adapters, twin critic and replay
// buffer; all share one backbone, trained on the mean of their actor losses. Writes
// DIR/backbone.h5 (the whole multi-task actor; `apb adapt --backbone` takes its backbone).
#include <cstdio>
#include <memory>
#include <string>

#include "common/error.h"
#include "rl/algos/td3_learner.h"
#include "sim/registry.h"
#include "tool/commands.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"
#include "tool/preset.h"
#include "tool/world.h"

namespace apb::tool {
namespace {

struct MetaTrainFlags {
  std::string preset, family, out;
  int tasks = 30;
  RunFlags run;
};

constexpr uint64_t kTaskSamplerStream = 0x7a5c'5a3d;

// The ranks but 0 step their tasks and take part in every collective that rank 0's
// RunWithOutput makes: the checkpoint's load and saves (rank 0 reads and writes the file), the
// evaluations' gathers, the policy file's after each of them and the final replay sample's
// (rank 0 writes them).
void RunOtherRank(rl::OffPolicyLoop& loop, const RunFlags& run) {
  if (!run.resume.empty()) loop.LoadCheckpoint("", {});
  if (run.checkpoint_every > 0)
    loop.set_checkpoint_hook(run.checkpoint_every, [&] { loop.SaveCheckpoint("", {}); });
  loop.Run({}, [&](const rl::EvalPoint&) { loop.SavePolicy(""); });
  loop.WriteFinalFiles("");
}

void Run(const MetaTrainFlags& f, CLI::App* cmd) {
  rl::Td3RunConfig config;
  config.loop.family = "cheetah-vel";
  config.loop.steps = 200000;
  config.loop.start_steps = 10000;
  {
    Preset preset = Preset::LoadWithOverrides(f.preset, f.run.sets, "meta_train");
    ApplyPreset(preset, &config, "meta_train");
    preset.CheckAllKeysUsed({"adapt"});
  }
  auto given = [&](const char* flag) { return cmd->count(flag) > 0; };
  if (given("--family")) config.loop.family = f.family;
  ApplyRunFlags(*cmd, f.run, &config.loop, &config.learner.td3.batch_size);
  if (f.tasks < 1 || f.tasks > 4096)
    throw Error("--tasks " + std::to_string(f.tasks) + ": must be in [1, 4096]");
  // the family's own training tasks (cheetah-dir meta-trains on cheetah-vel tasks)
  const sim::TaskFamily& family =
      sim::GetFamily(sim::GetFamily(config.loop.family).MetaTrainFamily());
  config.loop.family = family.Name();
  if (given("--tasks") || config.loop.params.size() <= 1) {
    Rng rng(config.loop.seed, kTaskSamplerStream);
    config.loop.params = family.SampleTrainParams(f.tasks, rng);
  }
  config.learner.td3.shared_backbone = true;
  ValidateFields(config, "apb meta-train");

  dist::Communicator& world = World();
  const std::unique_ptr<rl::OffPolicyLoop> loop = rl::MakeTd3Loop(config, &world);
  if (world.rank() > 0) return RunOtherRank(*loop, f.run);
  const RunOutput out =
      RunOutput::For(RunDirectory(f.out, f.run), "meta-train", config, "backbone.h5");
  if (world.size() > 1)
    std::printf("# %d MPI ranks, %lld tasks each (rank 0 writes the run directory)\n",
                world.size(), static_cast<long long>(world.BlockOf(config.loop.params.size()).size()));
  RunWithOutput(*loop, out, f.run);
}

}  // namespace

void RegisterMetaTrain(CLI::App& app) {
  auto f = std::make_shared<MetaTrainFlags>();
  CLI::App* cmd = app.add_subcommand("meta-train", "APB meta-training of a shared backbone");
  cmd->add_option("--preset", f->preset, "preset name (data/presets) or TOML file; reads [meta_train]");
  cmd->add_option("--family", f->family, "task family (default cheetah-vel)");
  cmd->add_option("--tasks", f->tasks, "meta-training tasks, sampled from the family (default 30)");
  AddRunFlags(cmd, "task", &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
