// What every training command writes into its run directory: the resolved config and the
// command line (once the run is known to start: a refused --resume changes nothing), after
// every evaluation the curve (CSV and HDF5) and the policy file, every K steps a checkpoint to
// resume from (DIR/checkpoint.h5), and the run's final files at the end. Typed on the
// TrainingRun interface, so every learner gets the same plumbing.
#pragma once

#include <string>

#include "common/config_fields.h"
#include "rl/training_run.h"
#include "tool/run_flags.h"

namespace apb::tool {

class RunOutput {
 public:
  // `command` names the run kind ("td3", "meta-train", ...); config_toml is the resolved config
  // and identity_toml the part of it a resumed run must match (common/config_fields.h).
  RunOutput(std::string dir, std::string command, std::string config_toml,
            std::string identity_toml, std::string policy_file = "policy.h5");

  // A config's two TOML forms from its field table.
  template <class Config>
  static RunOutput For(std::string dir, std::string command, const Config& config,
                       std::string policy_file = "policy.h5") {
    const std::string header = "resolved configuration of an apb " + command + " run";
    return RunOutput(std::move(dir), command, ConfigToToml(config, header),
                     ConfigToToml(config, header, /*identity_only=*/true), std::move(policy_file));
  }

  // Before a fresh run (no --resume): refuses a directory that holds another run's files
  // unless `overwrite`, which removes them. Then creates the directory, writes config.toml and
  // command.txt, and prints the config.
  void Begin(bool resumed, bool overwrite) const;
  // A run that trains nothing (apb maml --policy: a test of a trained policy): Begin for a
  // fresh run that announces `writes` (its files besides config.toml) and records the machine.
  void BeginUntrained(bool overwrite, const std::string& writes) const;
  // The curve so far and the current policy.
  void Write(const rl::TrainingRun& run) const;

  const std::string& dir() const { return dir_; }
  const std::string& config_toml() const { return toml_; }
  // How the progress header tells a user to continue a stopped run (default "--resume DIR");
  // commands whose run is one stage of theirs name their own command.
  const std::string& resume_hint() const { return resume_hint_; }
  RunOutput& set_resume_hint(std::string hint) {
    resume_hint_ = std::move(hint);
    return *this;
  }
  std::string checkpoint_path() const { return dir_ + "/checkpoint.h5"; }
  rl::RunDescription description() const;

 private:
  void BeginWriting(bool resumed, bool overwrite, const std::string& writes) const;

  std::string dir_, command_, toml_, identity_, policy_file_, resume_hint_;
};

// Before a run that tests a trained policy instead of training (--policy FILE): refuses
// --resume, and a FILE whose recorded meta-training settings (`recorded`, TOML) differ from this
// run's (`expected`), naming the first difference and the flags (`flags`) that set them.
void RequireSameMetaTraining(const RunFlags& flags, const std::string& policy,
                             const std::string& recorded, const std::string& expected,
                             const std::string& what_to_give);

// Runs `run` to the end with a progress line and the files above. With flags.resume, first
// loads the checkpoint of out's directory (a refusal changes nothing on disk).
void RunWithOutput(rl::TrainingRun& run, const RunOutput& out, const RunFlags& flags);

}  // namespace apb::tool
