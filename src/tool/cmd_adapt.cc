// apb adapt: OOD adaptation (apb.md §4). A fresh one-task learner whose backbone is loaded
// from meta-training and frozen (--backbone FILE), freshly initialised and frozen
// (--random-backbone, the "APB (random init)" variant), or trainable from a fan-in init
// (--scratch: the TD3 baseline under the same protocol). New adapters start from the scaled
// normal init; blocks of n_traj episodes then n_updates updates; adapters reset every n
// episodes; parameter or action noise. K seeds run in lockstep (--seeds).
#include <memory>
#include <sstream>
#include <string>

#include "common/error.h"
#include "rl/adaptation.h"
#include "rl/policy_file.h"
#include "storage/hdf5.h"
#include "rl/algos/td3_learner.h"
#include "tool/commands.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"
#include "tool/preset.h"

namespace apb::tool {
namespace {

struct AdaptFlags {
  std::string preset, out, backbone, explore;
  bool random_backbone = false, scratch = false, any_backbone = false;
  TaskFlags task;
  double param_noise = 0.0, init_scale = 0.0;
  int reset_every = 0;
  RunFlags run;
};

// The adaptation protocol of apb.md §5 with cheetah-vel's values; presets set the others.
rl::Td3RunConfig AdaptDefaults() {
  rl::Td3RunConfig c;
  c.loop.family = "cheetah-vel";
  c.loop.params = {-2.0};
  c.loop.steps = 50000;
  c.loop.start_steps = 0;
  c.loop.block_episodes = 10;
  c.loop.block_updates = 2000;
  rl::Td3LearnerConfig& l = c.learner;
  l.explore = "param";
  l.param_noise.sigma = 0.005;
  l.reset.every_episodes = 15;
  l.reset.init_scale = 0.001;  // also the policy initialization coefficient
  l.td3.batch_size = 512;
  l.td3.actor_lr = 1e-4f;
  l.td3.critic_lr = 3e-4f;  // the printed 0.05 stays selectable (td3.critic_lr)
  return c;
}

rl::Td3RunConfig ResolveConfig(const AdaptFlags& f, CLI::App* cmd) {
  rl::Td3RunConfig c = AdaptDefaults();
  {
    Preset preset = Preset::LoadWithOverrides(f.preset, f.run.sets, "adapt");
    ApplyPreset(preset, &c, "adapt");
    preset.CheckAllKeysUsed({"meta_train"});
  }
  auto given = [&](const char* flag) { return cmd->count(flag) > 0; };
  ApplyTaskFlags(*cmd, f.task, &c.loop);
  ApplyRunFlags(*cmd, f.run, &c.loop, &c.learner.td3.batch_size);
  rl::Td3LearnerConfig& l = c.learner;
  if (given("--explore")) l.explore = f.explore;
  if (given("--param-noise")) l.param_noise.sigma = f.param_noise;
  if (given("--init-scale")) l.reset.init_scale = f.init_scale;
  if (given("--reset-every")) l.reset.every_episodes = f.reset_every;
  if (f.scratch) l.reset.init_scale = 0.0;  // the baseline resets to a fan-in init
  ValidateFields(c, "apb adapt");
  return c;
}

// A backbone imported by scripts/reproduce carries its meta-training's [meta_train] section
// (attribute provenance_meta_train) and step budget (provenance_steps). With --preset both
// must match the preset's own, so that an experiment never adapts another's backbone.
void CheckBackboneProvenance(const std::string& backbone, const std::string& preset_name) {
  const h5::File f = h5::File::OpenReadOnly(backbone);
  if (H5Aexists(f.id(), "provenance_meta_train") <= 0) return;  // a plain apb meta-train file
  Preset stored = Preset::FromString(f.ReadStringAttribute("/", "provenance_meta_train"),
                                     backbone + " (provenance_meta_train)");
  Preset wanted = Preset::Load(preset_name);
  rl::Td3RunConfig a, b;
  ApplyPreset(stored, &a, "meta_train");
  ApplyPreset(wanted, &b, "meta_train");
  std::string why;
  if (H5Aexists(f.id(), "provenance_steps") > 0)
    a.loop.steps = f.ReadIntAttribute("/", "provenance_steps");
  if (a.loop.steps != b.loop.steps) {
    why = "steps = " + std::to_string(a.loop.steps) + " in the backbone, " +
          std::to_string(b.loop.steps) + " in the preset";
  }
  const std::string ta = ConfigToToml(a, "", true), tb = ConfigToToml(b, "", true);
  if (why.empty() && ta != tb) {
    std::istringstream sa(ta), sb(tb);
    for (std::string la, lb; std::getline(sa, la) && std::getline(sb, lb);) {
      if (la == lb) continue;
      why = "'" + la + "' in the backbone, '" + lb + "' in the preset";
      break;
    }
  }
  if (!why.empty()) {
    throw Error("apb adapt: --backbone " + backbone + " was meta-trained for another experiment "
                "than preset " + preset_name + " ([meta_train]: " + why +
                "); --any-backbone adapts it anyway");
  }
}

void Run(const AdaptFlags& f, CLI::App* cmd) {
  const int modes = !f.backbone.empty() + f.random_backbone + f.scratch;
  if (modes != 1)
    throw Error("apb adapt: give exactly one of --backbone FILE, --random-backbone, --scratch");
  rl::Td3RunConfig config = ResolveConfig(f, cmd);
  if (!f.backbone.empty()) {
    if (!f.preset.empty() && !f.any_backbone) CheckBackboneProvenance(f.backbone, f.preset);
    const rl::LoadedPolicy meta = rl::LoadPolicy(f.backbone);  // its architecture
    config.learner.td3.hidden = meta.info.config.hidden;
  }
  config.learner.td3.shared_backbone = false;  // each seed is an independent learner
  const std::unique_ptr<rl::OffPolicyLoop> loop = rl::MakeTd3Loop(config);
  const rl::AdaptMode adapt_mode = f.scratch           ? rl::AdaptMode::kScratch
                                   : f.random_backbone ? rl::AdaptMode::kRandomBackbone
                                                       : rl::AdaptMode::kMetaBackbone;
  loop->learner_as<rl::Td3Learner>().PrepareActor(
      [&](nn::ApbPolicy& actor) {
        rl::PrepareAdaptationActor(adapt_mode, f.backbone, config.learner.reset.init_scale,
                                   config.loop.seed, actor);
      },
      loop->explore_rngs());
  const char* mode = f.scratch ? "adapt-scratch" : f.random_backbone ? "adapt-random" : "adapt";
  const RunOutput out = RunOutput::For(RunDirectory(f.out, f.run), mode, config);
  RunWithOutput(*loop, out, f.run);
}

}  // namespace

void RegisterAdapt(CLI::App& app) {
  auto f = std::make_shared<AdaptFlags>();
  CLI::App* cmd = app.add_subcommand("adapt", "OOD adaptation of g, h on a frozen backbone");
  cmd->add_option("--backbone", f->backbone, "backbone.h5 from apb meta-train");
  cmd->add_flag("--random-backbone", f->random_backbone, "frozen random backbone (APB random init)");
  cmd->add_flag("--scratch", f->scratch, "train everything from scratch (the TD3 baseline)");
  cmd->add_flag("--any-backbone", f->any_backbone,
                "adapt a backbone whose recorded meta-training differs from --preset's");
  cmd->add_option("--preset", f->preset, "preset name (data/presets) or TOML file; reads [adapt]");
  AddTaskFlags(cmd, &f->task);
  AddRunFlags(cmd, "seed", &f->run);
  cmd->add_option("--explore", f->explore, "param (parameter noise on g, h) or action");
  cmd->add_option("--param-noise", f->param_noise, "parameter noise sigma");
  cmd->add_option("--init-scale", f->init_scale, "policy initialization coefficient of g, h");
  cmd->add_option("--reset-every", f->reset_every, "reset g, h every N episodes (0: never)");
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
