// apb sac: soft actor-critic (rl/algos/sac.h) on one task family, K seeds in lockstep, with the
// same flags, presets, progress, curves, checkpoints and --resume as apb td3. Writes
// DIR/config.toml, and after every evaluation DIR/curve.csv, DIR/curve.h5 and DIR/policy.h5.
#include <memory>
#include <string>

#include "rl/algos/sac.h"
#include "tool/commands.h"
#include "tool/preset.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"

namespace apb::tool {
namespace {

struct SacFlags {
  std::string preset, out;
  TaskFlags task;
  RunFlags run;
};

void Run(const SacFlags& f, CLI::App* cmd) {
  rl::SacRunConfig config;
  config.loop.start_steps = 10000;  // SAC's usual random phase (Haarnoja et al.: 10 000)
  {
    Preset preset = Preset::LoadWithOverrides(f.preset, f.run.sets, "");
    ApplyPreset(preset, &config);
    preset.CheckAllKeysUsed();
  }
  ApplyTaskFlags(*cmd, f.task, &config.loop);
  ApplyRunFlags(*cmd, f.run, &config.loop, &config.sac.batch_size);
  ValidateFields(config, "apb sac");
  const std::unique_ptr<rl::OffPolicyLoop> loop = rl::MakeSacLoop(config);
  RunWithOutput(*loop, RunOutput::For(RunDirectory(f.out, f.run), "sac", config), f.run);
}

}  // namespace

void RegisterSac(CLI::App& app) {
  auto f = std::make_shared<SacFlags>();
  CLI::App* cmd = app.add_subcommand("sac", "Soft actor-critic on one task, K seeds in lockstep");
  cmd->add_option("--preset", f->preset, "preset name (data/presets) or TOML file; keys of [sac]");
  AddTaskFlags(cmd, &f->task);
  AddRunFlags(cmd, "learner", &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
