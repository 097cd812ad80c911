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
  // What a checkpoint must have been written by: the command and the resolved config, less
  // the thread count (results are the same for any).
  std::string run_description() const;

 private:
  std::string dir_, command_, toml_, policy_file_;
};

// Runs the trainer to the end with a progress line, writing `out` after every evaluation, a
// checkpoint every flags.checkpoint_every steps and the replay-state sample at the end, and
// prints the final evaluation. With flags.resume, first loads out's checkpoint.
void RunWithOutput(rl::Td3Trainer& trainer, const RunOutput& out, const RunFlags& flags);

}  // namespace apb::tool
