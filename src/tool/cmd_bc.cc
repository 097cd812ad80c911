// apb bc: behaviour cloning from a dataset (apb.md §7). --mode apb trains g, h on a frozen
// backbone loaded from --backbone; --mode full trains the same architecture from scratch.
// Runs on the offline loop (rl/offline_loop.h): a progress line, DIR/config.toml and
// command.txt, the evaluation curve at H_eval (curve.csv, curve.h5), DIR/policy.h5,
// checkpoints and --resume as every training command; at the end DIR/bc.h5 (the last
// evaluation's returns, the loss curve, the settings), which scripts/plot_bc.py turns into the
// Figure-6-style bar chart.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numeric>
#include <string>

#include "common/error.h"
#include "common/file_checks.h"
#include "rl/algos/bc.h"
#include "rl/behaviour_cloning.h"
#include "rl/offline_loop.h"
#include "rl/policy_file.h"
#include "storage/dataset.h"
#include "storage/hdf5.h"
#include "storage/hdf5_append.h"
#include "storage/hdf5_atomic.h"
#include "tool/commands.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"

namespace apb::tool {
namespace {

struct BcFlags {
  std::string demos, backbone, out;
  rl::BcConfig config;
  int eval_horizon = 200, eval_episodes = 10, threads = 0;
  int64_t eval_every = 5000;
  RunFlags run;
};

constexpr int64_t kLossLogEvery = 100;  // bc.h5 keeps every 100th update's loss

void WriteResult(const BcFlags& f, const std::string& dir, const storage::Dataset& demos,
                 const std::vector<double>& losses, const std::vector<double>& returns) {
  std::vector<int64_t> steps;
  std::vector<double> logged;
  for (size_t u = 0; u < losses.size(); ++u) {
    if (u % kLossLogEvery != 0 && u + 1 != losses.size()) continue;
    steps.push_back(static_cast<int64_t>(u));
    logged.push_back(losses[u]);
  }
  h5::CreateAtomically(dir + "/bc.h5", [&](h5::File& h) {
    h.Write<double>("eval_returns", returns, {returns.size()});
    h.Write<int64_t>("loss_steps", steps, {steps.size()});
    h.Write<double>("losses", logged, {logged.size()});
    h.WriteAttribute("/", "mode", f.config.mode);
    h.WriteAttribute("/", "seed", static_cast<int64_t>(f.config.seed));
    h.WriteAttribute("/", "task_family", demos.info.task_family);
    h5::WriteDoubleAttribute(h, "/", "task_param", demos.info.task_param);
    h.WriteAttribute("/", "demos", f.demos);
    h.WriteAttribute("/", "backbone", f.backbone);
    h.WriteAttribute("/", "horizon_demo", demos.info.horizon);
    h.WriteAttribute("/", "horizon_eval", static_cast<int64_t>(f.eval_horizon));
    h.WriteAttribute("/", "updates", f.config.updates);
    h.WriteAttribute("/", "batch", static_cast<int64_t>(f.config.batch));
    h.WriteAttribute("/", "code_version", APB_VERSION);
  });
}

void Run(BcFlags& f, CLI::App* cmd) {
  rl::BcConfig& c = f.config;
  c.Validate();
  if (c.mode == "apb" && f.backbone.empty()) throw Error("bc: --mode apb needs --backbone");
  const std::string dir = RunDirectory(f.out, f.run);
  auto demos = std::make_shared<storage::Dataset>(storage::ReadDataset(f.demos));
  // before training: demos of another width would fail only afterwards, or overrun a buffer
  const int horizon = rl::RequireFamilyDims(demos->info.task_family, demos->info.task_param,
                                            demos->info.obs_dim, demos->info.act_dim,
                                            "bc: --demos " + f.demos);
  if (f.eval_horizon < 1 || f.eval_horizon > horizon)
    throw Error("bc: --eval-horizon must be in 1.." + std::to_string(horizon));
  if (f.eval_episodes < 1 || f.eval_episodes > rl::kMaxEvalEpisodes)
    throw Error("bc: --eval-episodes must be in 1.." + std::to_string(rl::kMaxEvalEpisodes));
  if (f.threads < 0) throw Error("bc: --threads must be >= 0 (0: all cores)");
  if (f.eval_every < 1) throw Error("bc: --eval-every must be >= 1");
  // the outputs, before hours of training: files we may replace
  for (const char* name : {"/policy.h5", "/bc.h5"}) RequireReplaceable(dir + name, "bc");
  if (c.mode == "apb" && !cmd->count("--hidden")) c.hidden = rl::CheckpointHidden(f.backbone, c.hidden);
  auto absolute = [](const std::string& p) {
    return p.empty() ? p : std::filesystem::absolute(p).lexically_normal().string();
  };
  rl::BcRunConfig rc{.loop = {.family = demos->info.task_family,
                              .params = {demos->info.task_param},
                              .updates = c.updates,
                              .eval_every = f.eval_every,
                              .eval_episodes = f.eval_episodes,
                              .eval_horizon = f.eval_horizon,
                              .seed = c.seed,
                              .num_threads = f.threads},
                     .demos = absolute(f.demos),
                     .backbone = absolute(c.mode == "apb" ? f.backbone : ""),
                     .bc = c};
  ValidateFields(rc, "apb bc");
  auto policy = rl::MakeBcPolicy(c, demos->info.task_family, demos->info.obs_dim,
                                 demos->info.act_dim, rc.backbone);
  rl::OfflineLoop loop(rc.loop, std::make_unique<rl::BcLearner>(c, demos, std::move(policy)));
  RunWithOutput(loop, RunOutput::For(dir, "bc", rc), f.run);
  const std::vector<double>& returns = loop.last_episode_returns();
  WriteResult(f, dir, *demos, loop.losses(), returns);
  const double mean = std::accumulate(returns.begin(), returns.end(), 0.0) / returns.size();
  std::printf("bc %s seed %llu: final loss %.5f, mean return %.2f over %zu episodes of %d steps\n",
              c.mode.c_str(), static_cast<unsigned long long>(c.seed), loop.losses().back(), mean,
              returns.size(), f.eval_horizon);
}

}  // namespace

void RegisterBc(CLI::App& app) {
  auto f = std::make_shared<BcFlags>();
  CLI::App* cmd = app.add_subcommand("bc", "Behaviour cloning: APB-BC or the full model");
  cmd->add_option("--demos", f->demos, "demonstration dataset (apb collect)")->required();
  cmd->add_option("--backbone", f->backbone, "checkpoint with actor/backbone (apb mode)");
  cmd->add_option("--mode", f->config.mode, "apb (frozen backbone, train g, h) or full");
  cmd->add_option("--seed", f->config.seed, "seed of init, minibatches and evaluation");
  cmd->add_option("--updates", f->config.updates, "Adam updates (default 20000)");
  cmd->add_option("--batch", f->config.batch, "minibatch rows (default 2048)");
  cmd->add_option("--lr", f->config.learning_rate, "learning rate (0: per family, apb.md §7)");
  cmd->add_option("--init-scale", f->config.init_scale,
                  "adapter init scale (apb mode; <0: per family, apb.md §5)");
  cmd->add_option("--backbone-learner", f->config.backbone_learner,
                  "learner of a multi-learner policy file to take the backbone from (default 0)");
  cmd->add_option("--hidden", f->config.hidden, "backbone widths (default: the checkpoint's, or 256 256)");
  cmd->add_option("--eval-horizon", f->eval_horizon, "evaluation episode length H_eval (default 200)");
  cmd->add_option("--eval-episodes", f->eval_episodes, "evaluation episodes (default 10)");
  cmd->add_option("--eval-every", f->eval_every, "updates between evaluations (default 5000)");
  cmd->add_option("--threads", f->threads, "worker threads (0: all cores)");
  AddOutputFlags(cmd, &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
