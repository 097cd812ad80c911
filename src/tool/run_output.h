// What every training command writes into its run directory: the resolved config and the
// command line (once), after every evaluation the curve (CSV and HDF5) and the actor (policy
// file), and every K steps a checkpoint to resume from (DIR/checkpoint.h5).
#pragma once

#include <string>

#include "rl/td3_trainer.h"
#include "tool/run_flags.h"

namespace apb::tool {

class RunOutput {
 public:
  // Creates `dir`, writes dir/config.toml and prints the config; `command` names the run kind.
  RunOutput(std::string dir, std::string command, const rl::Td3RunConfig& config,
            std::string policy_file = "policy.h5");

  // The curve so far and the current actor.
  void Write(rl::Td3Trainer& trainer) const;
  // dir/replay_states.h5: up to `per_task` states of every task's replay buffer, evenly spaced
  // through it (the inputs of `apb coverage`).
  void WriteReplayStates(const rl::Td3Trainer& trainer, int64_t per_task) const;

  const std::string& dir() const { return dir_; }
  const std::string& config_toml() const { return toml_; }
  std::string checkpoint_path() const { return dir_ + "/checkpoint.h5"; }
  // What a checkpoint records of its run: the command and the resolved config.
  std::string run_description() const;
  // The part of a run description a resumed run must match: all but the thread count
  // (results are the same for any) and the step budget (a run may be extended).
  static std::string RunIdentity(const std::string& description);

 private:
  std::string dir_, command_, toml_, policy_file_;
};

// Runs the trainer to the end with a progress line, writing `out` after every evaluation, a
// checkpoint every flags.checkpoint_every steps and the replay-state sample at the end, and
// prints the final evaluation. With flags.resume, first loads out's checkpoint.
void RunWithOutput(rl::Td3Trainer& trainer, const RunOutput& out, const RunFlags& flags);

}  // namespace apb::tool
