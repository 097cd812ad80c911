// apb td3: the standard-TD3 baseline (and TD3 validation) on one task family, K seeds in
// lockstep. Writes DIR/config.toml, and after every evaluation DIR/curve.csv, DIR/curve.h5 and
// DIR/policy.h5 (the actor, readable by rl::LoadPolicy).
#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>

#include "common/error.h"
#include "rl/collect.h"
#include "rl/algos/td3_learner.h"
#include "sim/registry.h"
#include "storage/dataset.h"
#include "tool/commands.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"
#include "tool/preset.h"

namespace apb::tool {
namespace {

struct Td3Flags {
  std::string preset, out;
  TaskFlags task;
  RunFlags run;
  double expl_noise = 0.0, param_noise = 0.0;
  std::string explore;
  int reset_every = 0;
  std::string dump;  // dataset file(s) of every collected transition (docs/datasets.md)
  std::string dump_compression = "none";
  bool dump_checksum = false;
};

void Run(const Td3Flags& f, CLI::App* cmd) {
  rl::Td3RunConfig config;
  {
    Preset preset = Preset::LoadWithOverrides(f.preset, f.run.sets, "");
    ApplyPreset(preset, &config);
    preset.CheckAllKeysUsed();
  }
  auto given = [&](const char* flag) { return cmd->count(flag) > 0; };
  ApplyTaskFlags(*cmd, f.task, &config.loop);
  ApplyRunFlags(*cmd, f.run, &config.loop, &config.learner.td3.batch_size);
  rl::Td3LearnerConfig& l = config.learner;
  if (given("--expl-noise")) l.expl_noise = f.expl_noise;
  if (given("--explore")) l.explore = f.explore;
  if (given("--param-noise")) l.param_noise.sigma = f.param_noise;
  if (given("--reset-every")) l.reset.every_episodes = f.reset_every;
  ValidateFields(config, "apb td3");
  if (f.dump.empty() && (given("--dump-compression") || given("--dump-checksum")))
    throw Error("--dump-compression and --dump-checksum need --dump");
  storage::DatasetOptions dump_layout = storage::DatasetOptions::FromLayout(
      f.dump_compression + (f.dump_checksum ? "+fletcher32" : ""), "--dump-compression");
  if (!f.dump.empty() && !f.run.resume.empty()) {
    throw Error("--dump cannot be combined with --resume: the dataset of the stopped run ends "
                "where it stopped, not at its checkpoint");
  }
  if (!f.dump.empty() && std::filesystem::is_directory(f.dump))
    throw Error("--dump " + f.dump + ": is a directory; give a file name");
  if (const auto parent = std::filesystem::path(f.dump).parent_path();
      !f.dump.empty() && !parent.empty() && !std::filesystem::is_directory(parent))
    throw Error("--dump " + f.dump + ": no directory " + parent.string() + " to write it in");

  const std::unique_ptr<rl::OffPolicyLoop> loop = rl::MakeTd3Loop(config);  // validates first
  const RunOutput out = RunOutput::For(RunDirectory(f.out, f.run), "td3", config);
  std::unique_ptr<rl::TransitionDumper> dumper;
  if (!f.dump.empty()) {
    const nn::ApbPolicyConfig& pc = loop->learner_as<rl::Td3Learner>().td3().actor().config();
    // no chunk larger than a learner's whole run: HDF5 writes a partial chunk whole
    dump_layout.append.chunk_rows =
        std::max<int64_t>(1, std::min(dump_layout.append.chunk_rows, config.loop.steps));
    dumper = std::make_unique<rl::TransitionDumper>(
        f.dump, config.loop.family, config.loop.params, config.loop.seed,
        static_cast<int>(pc.obs_dim), static_cast<int>(pc.act_dim),
        sim::GetFamily(config.loop.family).Horizon(), dump_layout);
    loop->set_transition_sink([&](const rl::TransitionRows& r) { dumper->Add(r); });
  }
  RunWithOutput(*loop, out, f.run);
  if (dumper) dumper->Close();
}

}  // namespace

void RegisterTd3(CLI::App& app) {
  auto f = std::make_shared<Td3Flags>();
  CLI::App* cmd = app.add_subcommand("td3", "Standard TD3 on one task, K seeds in lockstep");
  cmd->add_option("--preset", f->preset, "preset name (data/presets) or TOML file");
  AddTaskFlags(cmd, &f->task);
  AddRunFlags(cmd, "learner", &f->run);
  cmd->add_option("--expl-noise", f->expl_noise, "Gaussian action noise sigma");
  cmd->add_option("--explore", f->explore, "exploration: action (Gaussian) or param (parameter noise)");
  cmd->add_option("--param-noise", f->param_noise, "parameter noise sigma (with --explore param)");
  cmd->add_option("--reset-every", f->reset_every, "reset the adapters every N episodes (0: never)");
  cmd->add_option("--dump", f->dump,
                  "write every transition to this dataset (one file per learner: NAME-learnerK.h5)");
  cmd->add_option("--dump-compression", f->dump_compression,
                  "--dump: none, gzipN or shuffle-gzipN (default none)");
  cmd->add_flag("--dump-checksum", f->dump_checksum,
                "--dump: Fletcher-32 checksum per chunk (slower; flipped bytes fail on read)");
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
