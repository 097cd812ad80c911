// apb bc: behaviour cloning from a dataset (apb.md §7). --mode apb trains g, h on a frozen
// backbone loaded from --backbone; --mode full trains the same architecture from scratch.
// Writes DIR/policy.h5 and DIR/bc.h5 (eval returns at H_eval, the loss curve, the settings);
// scripts/plot_bc.py turns several runs into the Figure-6-style bar chart.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numeric>
#include <string>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/file_checks.h"
#include "rl/behaviour_cloning.h"
#include "rl/policy_file.h"
#include "storage/dataset.h"
#include "storage/hdf5.h"
#include "storage/hdf5_append.h"
#include "tool/commands.h"

namespace apb::tool {
namespace {

struct BcFlags {
  std::string demos, backbone, out;
  rl::BcConfig config;
  int eval_horizon = 200, eval_episodes = 10, threads = 0;
};

void WriteResult(const BcFlags& f, const storage::Dataset& demos, const rl::BcResult& r,
                 const std::vector<double>& returns) {
  WriteAtomically(f.out + "/bc.h5", [&](const std::string& tmp) {
    h5::File h = h5::File::Create(tmp);
    h.Write<double>("eval_returns", returns, {returns.size()});
    h.Write<int64_t>("loss_steps", r.steps, {r.steps.size()});
    h.Write<double>("losses", r.losses, {r.losses.size()});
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
    h.Close();
  });
}

void Run(BcFlags& f, CLI::App* cmd) {
  rl::BcConfig& c = f.config;
  c.Validate();
  if (c.mode == "apb" && f.backbone.empty()) throw Error("bc: --mode apb needs --backbone");
  const storage::Dataset demos = storage::ReadDataset(f.demos);
  // before training: demos of another width would fail only afterwards, or overrun a buffer
  const int horizon = rl::RequireFamilyDims(demos.info.task_family, demos.info.task_param,
                                            demos.info.obs_dim, demos.info.act_dim,
                                            "bc: --demos " + f.demos);
  if (f.eval_horizon < 1 || f.eval_horizon > horizon)
    throw Error("bc: --eval-horizon must be in 1.." + std::to_string(horizon));
  if (f.eval_episodes < 1 || f.eval_episodes > rl::kMaxEvalEpisodes)
    throw Error("bc: --eval-episodes must be in 1.." + std::to_string(rl::kMaxEvalEpisodes));
  if (f.threads < 0) throw Error("bc: --threads must be >= 0 (0: all cores)");
  // the outputs, before hours of training: a directory we can write, files we may replace
  std::error_code ec;
  std::filesystem::create_directories(f.out, ec);
  if (ec || !std::filesystem::is_directory(f.out))
    throw Error("bc: cannot create the output directory " + f.out + ": " + ec.message());
  for (const char* name : {"/policy.h5", "/bc.h5"}) RequireReplaceable(f.out + name, "bc");
  if (c.mode == "apb" && !cmd->count("--hidden")) c.hidden = rl::CheckpointHidden(f.backbone, c.hidden);
  auto policy = rl::MakeBcPolicy(c, demos.info.task_family, demos.info.obs_dim,
                                 demos.info.act_dim, c.mode == "apb" ? f.backbone : "");
  const rl::BcResult r = rl::TrainBc(demos, c, policy.get());
  const std::vector<double> returns =
      rl::EvaluatePolicy(*policy, demos.info.task_family, demos.info.task_param, f.eval_horizon,
                         f.eval_episodes, c.seed, f.threads);
  rl::SavePolicy(f.out + "/policy.h5", *policy,
                 {policy->config(), demos.info.task_family, {demos.info.task_param}});
  WriteResult(f, demos, r, returns);
  const double mean = std::accumulate(returns.begin(), returns.end(), 0.0) / returns.size();
  std::printf("bc %s seed %llu: final loss %.5f, mean return %.2f over %zu episodes of %d steps\n",
              c.mode.c_str(), static_cast<unsigned long long>(c.seed), r.losses.back(), mean,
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
  cmd->add_option("--threads", f->threads, "worker threads for evaluation (0: all cores)");
  cmd->add_option("--out", f->out, "output directory")->required();
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
