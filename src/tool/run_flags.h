// The flags every training command shares (budget, seed, evaluation, batch, threads): added
// to a subcommand once, and applied over a preset only where the user gave them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "rl/off_policy_loop.h"

namespace apb::tool {

struct RunFlags {
  int64_t steps = 0, start_steps = 0, eval_every = 0;
  int eval_episodes = 0, batch = 0, threads = 0;
  uint64_t seed = 0;
  int64_t checkpoint_every = 10000;  // steps between DIR/checkpoint.h5 writes; 0: none
  std::string resume;                // a run directory to continue from its checkpoint
  std::vector<std::string> sets;     // --set key=value preset overrides
  bool overwrite = false;            // a fresh run may replace the run in --out
};

// The task of a single-task run: --family, --param and --seeds (K learners on that task).
struct TaskFlags {
  std::string family;
  double param = 0.0;
  int seeds = 1;
};

void AddTaskFlags(CLI::App* cmd, TaskFlags* flags);
// Overrides loop->family and loop->params (K copies of --param, or of the preset's first
// parameter) where the flags were given; --seeds outside [1, 4096] is an error.
void ApplyTaskFlags(const CLI::App& cmd, const TaskFlags& flags, rl::OffPolicyConfig* loop);

// `unit` names what a step counts for in the help ("learner", "task", "seed").
void AddRunFlags(CLI::App* cmd, const char* unit, RunFlags* flags);
// Only the run-directory flags (--checkpoint-every, --resume, --overwrite), for commands whose
// budget is not in environment steps (apb bc).
void AddOutputFlags(CLI::App* cmd, RunFlags* flags);

// The run directory: --out, or the --resume directory (they must agree if both are given).
std::string RunDirectory(const std::string& out, const RunFlags& flags);

// Overrides the fields of *loop (and the learner's *batch_size) whose flags were given on the
// command line.
void ApplyRunFlags(const CLI::App& cmd, const RunFlags& flags, rl::OffPolicyConfig* loop,
                   int* batch_size);

}  // namespace apb::tool
