#include "tool/run_flags.h"

#include <filesystem>
#include <string>

#include "common/error.h"

namespace apb::tool {

void AddTaskFlags(CLI::App* cmd, TaskFlags* f) {
  cmd->add_option("--family", f->family, "task family");
  cmd->add_option("--param", f->param, "task parameter (velocity, direction, angle, alpha)");
  cmd->add_option("--seeds", f->seeds, "independent learners in lockstep (default 1)");
}

void ApplyTaskFlags(const CLI::App& cmd, const TaskFlags& f, rl::OffPolicyConfig* loop) {
  auto given = [&](const char* flag) { return cmd.count(flag) > 0; };
  if (given("--seeds") && (f.seeds < 1 || f.seeds > 4096))
    throw Error("--seeds " + std::to_string(f.seeds) + ": must be in [1, 4096]");
  if (given("--family")) loop->family = f.family;
  if (given("--param") || given("--seeds"))
    loop->params.assign(f.seeds, given("--param") ? f.param : loop->params.at(0));
}

void AddRunFlags(CLI::App* cmd, const char* unit, RunFlags* f) {
  const std::string per = std::string(" per ") + unit;
  cmd->add_option("--steps", f->steps, "environment steps" + per);
  cmd->add_option("--seed", f->seed, "random seed");
  cmd->add_option("--start-steps", f->start_steps, "uniform random actions before this step");
  cmd->add_option("--eval-every", f->eval_every, "steps between evaluations");
  cmd->add_option("--eval-episodes", f->eval_episodes, "episodes" + per + " per evaluation");
  cmd->add_option("--batch", f->batch, "minibatch rows" + per);
  cmd->add_option("--threads", f->threads, "worker threads (0: all cores)");
  cmd->add_option("--set", f->sets,
                  "override a preset key, as in the preset's section: --set td3.critic_lr=0.05 "
                  "(repeatable)");
  AddOutputFlags(cmd, f);
}

void AddOutputFlags(CLI::App* cmd, RunFlags* f) {
  cmd->add_option("--checkpoint-every", f->checkpoint_every,
                  "steps (updates) between checkpoints to DIR/checkpoint.h5 (0: none; default " +
                      std::to_string(f->checkpoint_every) + ")");
  cmd->add_option("--resume", f->resume,
                  "continue the run in this directory from its checkpoint (alone: with the "
                  "run's own command line)");
  cmd->add_flag("--overwrite", f->overwrite,
                "replace the run that --out already holds (default: refuse to mix two runs)");
}

std::string RunDirectory(const std::string& out, const RunFlags& f) {
  if (out.empty() && f.resume.empty()) throw Error("--out DIR is required (or --resume DIR)");
  if (f.resume.empty()) return out;
  if (!out.empty() && std::filesystem::weakly_canonical(out) !=
                          std::filesystem::weakly_canonical(f.resume)) {
    throw Error("--out " + out + " and --resume " + f.resume + " name different directories");
  }
  return f.resume;
}

void ApplyRunFlags(const CLI::App& cmd, const RunFlags& f, rl::OffPolicyConfig* c,
                   int* batch_size) {
  if (f.checkpoint_every < 0) throw Error("--checkpoint-every must be >= 0");
  if (f.overwrite && !f.resume.empty()) throw Error("--overwrite cannot be combined with --resume");
  auto given = [&](const char* flag) { return cmd.count(flag) > 0; };
  if (given("--steps")) c->steps = f.steps;
  if (given("--seed")) c->seed = f.seed;
  if (given("--start-steps")) c->start_steps = f.start_steps;
  if (given("--eval-every")) c->eval_every = f.eval_every;
  if (given("--eval-episodes")) c->eval_episodes = f.eval_episodes;
  if (given("--batch")) *batch_size = f.batch;
  if (given("--threads")) c->num_threads = f.threads;
}

}  // namespace apb::tool
