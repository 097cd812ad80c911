// apb meta-dt: Meta-DT's offline stages on a directory of per-task datasets (one HDF5 file per
// training task, read in file-name order; docs/meta_dt.md), one run per stage. Stage 0, the
// datasets, is `apb meta-dt collect --preset P --out D` (cmd_meta_dt_collect.cc: D/data).
//   apb meta-dt world-model --data DIR --preset P --out WM      stage 1 -> WM/world_model.h5
//   apb meta-dt train --data DIR --world-model WM/world_model.h5 --preset P --out DT
//                                                               stage 2 -> DT/policy.h5
// Presets: data/presets/meta_dt/ (`--preset cheetah-vel`), keys of [meta_dt]. Each stage runs
// on the loss-curve loop (rl/loss_curve_loop.h): a progress line, DIR/config.toml and
// command.txt, the training-loss curve (curve.csv, curve.h5: the mean minibatch loss of every
// eval_every updates), the model file at every curve point, checkpoints and --resume as every
// training command. The test stage, on one task (seconds; no checkpoint):
//   apb meta-dt test --preset P --policy DT/policy.h5 --world-model WM/world_model.h5
//                    --family F --param P --out DIR      -> DIR/ood_curve.csv, ood_episodes.h5
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <oneapi/tbb/global_control.h>

#include "common/error.h"
#include "rl/algos/meta_dt.h"
#include "rl/algos/meta_dt_rollout.h"
#include "rl/loss_curve_loop.h"
#include "sim/batch_sim.h"
#include "sim/model.h"
#include "storage/curve_file.h"
#include "storage/dataset.h"
#include "tool/commands.h"
#include "tool/preset.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"

namespace apb::tool {

std::string MetaDtPresetPath(const std::string& name) {
  const bool path = name.find('/') != std::string::npos ||
                    (name.size() > 5 && name.ends_with(".toml"));
  return name.empty() || path ? name : sim::DataDir() + "/presets/meta_dt/" + name + ".toml";
}

namespace {

struct MetaDtFlags {
  std::string preset, data, world_model, out;
  int64_t updates = 0, eval_every = 0;
  uint64_t seed = 0;
  int threads = 0;
  bool reduced = false;
  RunFlags run;
};

std::string Absolute(const std::string& p) {
  return p.empty() ? p : std::filesystem::absolute(p).lexically_normal().string();
}

// The per-task datasets of `dir`: every regular *.h5 file, in name order, of one family.
std::vector<storage::Dataset> ReadTaskDatasets(const std::string& dir) {
  if (!std::filesystem::is_directory(dir))
    throw Error("meta-dt: --data " + dir + " is not a directory");
  std::vector<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.is_regular_file() && entry.path().extension() == ".h5")
      files.push_back(entry.path().string());
  std::sort(files.begin(), files.end());
  if (files.empty())
    throw Error("meta-dt: --data " + dir + " holds no .h5 dataset (one per training task)");
  std::vector<storage::Dataset> tasks;
  for (const std::string& f : files) {
    tasks.push_back(storage::ReadDataset(f));
    if (tasks.back().info.task_family != tasks.front().info.task_family)
      throw Error("meta-dt: " + f + " is of family " + tasks.back().info.task_family + ", " +
                  files.front() + " of " + tasks.front().info.task_family);
  }
  return tasks;
}

rl::MetaDtRunConfig ResolveConfig(const MetaDtFlags& f, const CLI::App* cmd, bool train) {
  rl::MetaDtRunConfig c;
  {
    Preset preset = Preset::LoadWithOverrides(MetaDtPresetPath(f.preset), f.run.sets, "meta_dt");
    ApplyPreset(preset, &c, "meta_dt");
    preset.CheckAllKeysUsed({"collect"});  // stage 0's
  }
  auto given = [&](const char* flag) {  // --world-model is stage 2's alone
    const CLI::Option* o = cmd->get_option_no_throw(flag);
    return o != nullptr && o->count() > 0;
  };
  if (f.reduced) {  // the preset's reduced budget of this stage
    const char* key = train ? "reduced_train_updates" : "reduced_world_model_epochs";
    if (train ? c.reduced_train_updates == 0 : c.reduced_world_model_epochs == 0)
      throw Error(std::string("meta-dt: --reduced: the preset has no meta_dt.") + key);
    if (train) {
      c.train_updates = c.reduced_train_updates;
    } else {
      c.world_model_epochs = c.reduced_world_model_epochs;
      c.world_model_updates = 0;
    }
  }
  if (given("--data")) c.data = f.data;
  if (given("--world-model")) c.world_model_file = f.world_model;
  if (given("--updates")) (train ? c.train_updates : c.world_model_updates) = f.updates;
  if (given("--eval-every")) c.eval_every = f.eval_every;
  if (given("--seed")) c.seed = f.seed;
  if (given("--threads")) c.num_threads = f.threads;
  if (c.data.empty()) throw Error("meta-dt: --data DIR is required");
  if (train && c.world_model_file.empty())
    throw Error("meta-dt train: --world-model FILE is required (apb meta-dt world-model)");
  if (!train) c.world_model_file.clear();  // stage 1 reads none
  c.data = Absolute(c.data);
  c.world_model_file = Absolute(c.world_model_file);
  ValidateFields(c, train ? "apb meta-dt train" : "apb meta-dt world-model");
  return c;
}

void Run(const MetaDtFlags& f, const CLI::App* cmd, bool train) {
  const rl::MetaDtRunConfig c = ResolveConfig(f, cmd, train);
  const std::string dir = RunDirectory(f.out, f.run);
  const std::vector<storage::Dataset> tasks = ReadTaskDatasets(c.data);
  std::vector<const storage::Dataset*> views;
  std::vector<double> params;
  for (const storage::Dataset& d : tasks) {
    views.push_back(&d);
    params.push_back(d.info.task_param);
  }
  const int64_t max_timestep =
      c.transformer.max_timestep > 0 ? c.transformer.max_timestep : rl::LongestEpisode(views);
  rl::DtSegmentSampler data(views, rl::SegmentConfig(c.world_model, c.transformer, max_timestep));
  int64_t updates = c.train_updates;
  if (!train) {  // the reference counts epochs of minibatches over all tasks' transitions
    int64_t transitions = 0;
    for (const storage::Dataset& d : tasks) transitions += d.size();
    updates = c.world_model_updates > 0
                  ? c.world_model_updates
                  : static_cast<int64_t>(std::ceil(c.world_model_epochs * transitions /
                                                   static_cast<double>(c.world_model.batch)));
    if (updates < 1) throw Error("meta-dt world-model: world_model_updates or _epochs must be > 0");
  }
  const rl::LossCurveConfig loop{.family = tasks.front().info.task_family,
                                 .params = params,
                                 .updates = updates,
                                 .eval_every = c.eval_every,
                                 .num_threads = c.num_threads};
  std::unique_ptr<rl::LossLearner> learner;
  if (!train) {
    learner = std::make_unique<rl::WorldModelLearner>(c.world_model, data, c.seed);
  } else {
    // the frozen world model: every transition's z and every prompt start's error weight
    nn::ParamSet wm_params;
    rl::MetaDtWorldModel wm(wm_params, "world_model", c.world_model, data.state_dim(),
                            data.act_dim(), wm_params.AddGroup("world_model"));
    wm_params.Allocate();
    rl::LoadWorldModel(c.world_model_file, c.world_model, wm_params);
    rl::WorldModelCache cache = wm.MakeCache(1024);
    rl::AttachContexts(wm, cache, data);
    learner = std::make_unique<rl::MetaDtLearner>(c.transformer, data, c.seed);
  }
  rl::LossCurveLoop run(loop, std::move(learner));
  const std::string command = train ? "meta-dt train" : "meta-dt world-model";
  RunWithOutput(run, RunOutput::For(dir, command, c, train ? "policy.h5" : "world_model.h5"),
                f.run);
}

struct TestFlags {
  std::string preset, policy, world_model, family, out, prompt_data;
  std::vector<std::string> sets;
  double param = 0.0;
  int episodes = 5, horizon = 0, threads = 0;
  uint64_t seed = 0;
};

// The test stage on one (OOD) task: DIR/ood_curve.csv (episode, return) and DIR/ood_episodes.h5
// (the episodes, in the dataset layout). Seconds of work: no checkpoint, no resume.
void RunTest(const TestFlags& f) {
  if (f.out.empty()) throw Error("meta-dt test: --out DIR is required");
  if (f.family.empty()) throw Error("meta-dt test: --family F is required (with --param P)");
  rl::MetaDtRunConfig c;
  {
    Preset preset = Preset::LoadWithOverrides(MetaDtPresetPath(f.preset), f.sets, "meta_dt");
    ApplyPreset(preset, &c, "meta_dt");
    preset.CheckAllKeysUsed({"collect"});  // stage 0's
  }
  std::optional<tbb::global_control> thread_limit;
  if (f.threads > 0) thread_limit.emplace(tbb::global_control::max_allowed_parallelism, f.threads);
  sim::BatchSim sim({.family = f.family, .params = {f.param}, .seed = f.seed,
                     .num_threads = f.threads});
  rl::LoadedMetaDt dt =
      rl::LoadMetaDtPolicy(f.policy, c.transformer, c.world_model.context_dim, sim.act_dim());
  nn::ParamSet wm_params;
  rl::MetaDtWorldModel wm(wm_params, "world_model", c.world_model, sim.obs_dim(), sim.act_dim(),
                          wm_params.AddGroup("world_model"));
  wm_params.Allocate();
  rl::LoadWorldModel(f.world_model, c.world_model, wm_params);
  std::optional<storage::Dataset> prompt_data;
  if (!f.prompt_data.empty()) {
    prompt_data = storage::ReadDataset(f.prompt_data);
    if (prompt_data->info.obs_dim != sim.obs_dim() || prompt_data->info.act_dim != sim.act_dim())
      throw Error("meta-dt test: --prompt-data " + f.prompt_data + " has observation/action "
                  "widths " + std::to_string(prompt_data->info.obs_dim) + "/" +
                  std::to_string(prompt_data->info.act_dim) + ", the task " +
                  std::to_string(sim.obs_dim()) + "/" + std::to_string(sim.act_dim()));
  }
  // the OOD task has no dataset: the target is the training datasets' best return
  const rl::MetaDtTestConfig config{.episodes = f.episodes,
                                    .horizon = f.horizon,
                                    .target_return = dt.MaxReturn(),
                                    .return_scale = dt.divisor,
                                    .max_timestep = dt.max_timestep,
                                    .seed = f.seed,
                                    .prompt_data = prompt_data ? &*prompt_data : nullptr};
  const rl::MetaDtTestResult r =
      rl::RunMetaDtTest(*dt.model, wm, dt.state_mean, dt.state_std, config, sim);
  std::filesystem::create_directories(f.out);
  std::string csv = "episode,prompted,return\n";
  for (size_t e = 0; e < r.returns.size(); ++e)
    csv += std::to_string(e) + "," +
           ((e > 0 || prompt_data) && c.transformer.prompt_length > 0 ? "1" : "0") +
           "," + config_fields::Format(r.returns[e]) + "\n";
  storage::WriteTextFileAtomically(f.out + "/ood_curve.csv", csv);
  storage::WriteDataset(f.out + "/ood_episodes.h5", r.history);
  std::printf("meta-dt test on %s %g, target return %.2f:", f.family.c_str(), f.param,
              config.target_return);
  for (double ret : r.returns) std::printf(" %.2f", ret);
  std::printf("\n");
}

void AddStageFlags(CLI::App* cmd, MetaDtFlags* f) {
  cmd->add_option("--preset", f->preset,
                  "experiment (data/presets/meta_dt: cheetah-vel, cheetah-dir, ant-dir, ant-goal, "
                  "hopper-rand-params, walker-rand-params) or TOML file; keys of [meta_dt]");
  cmd->add_option("--set", f->run.sets, "preset override key=value (below [meta_dt])");
  cmd->add_option("--data", f->data, "directory of per-task datasets (apb collect), one per task");
  cmd->add_option("--updates", f->updates, "this stage's updates (default: the preset's)");
  cmd->add_flag("--reduced", f->reduced,
                "the preset's reduced budget: reduced_world_model_epochs (world-model), "
                "reduced_train_updates (train)");
  cmd->add_option("--eval-every", f->eval_every, "updates per loss-curve point");
  cmd->add_option("--seed", f->seed, "seed of init and minibatches");
  cmd->add_option("--threads", f->threads, "worker threads (0: all cores)");
  AddOutputFlags(cmd, &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
}

}  // namespace

void RegisterMetaDt(CLI::App& app) {
  CLI::App* top =
      app.add_subcommand("meta-dt", "Meta-DT's stages: collect, world-model, train, test");
  top->require_subcommand(1);
  RegisterMetaDtCollect(*top);
  auto wm = std::make_shared<MetaDtFlags>();
  CLI::App* stage1 = top->add_subcommand("world-model", "stage 1: the context encoder + decoder");
  AddStageFlags(stage1, wm.get());
  stage1->callback([wm, stage1] { Run(*wm, stage1, false); });
  auto dt = std::make_shared<MetaDtFlags>();
  CLI::App* stage2 =
      top->add_subcommand("train", "stage 2: the decision transformer on the frozen world model");
  AddStageFlags(stage2, dt.get());
  stage2->add_option("--world-model", dt->world_model,
                     "stage 1's world_model.h5 (apb meta-dt world-model --out DIR)");
  stage2->callback([dt, stage2] { Run(*dt, stage2, true); });
  auto test = std::make_shared<TestFlags>();
  CLI::App* stage3 = top->add_subcommand(
      "test", "the test stage on one task: zero-shot, then prompted from its own episodes");
  stage3->add_option("--preset", test->preset, "the preset both stages ran with");
  stage3->add_option("--set", test->sets, "preset override key=value (below [meta_dt])");
  stage3->add_option("--policy", test->policy, "stage 2's policy.h5")->required();
  stage3->add_option("--world-model", test->world_model, "stage 1's world_model.h5")->required();
  stage3->add_option("--family", test->family, "task family")->required();
  stage3->add_option("--param", test->param, "task parameter (the OOD task)");
  stage3->add_option("--episodes", test->episodes, "successive episodes (default 5)");
  stage3->add_option("--horizon", test->horizon, "steps per episode (0: the family's)");
  stage3->add_option("--prompt-data", test->prompt_data,
                     "prompt every episode from this dataset (a training task's .h5, as the "
                     "reference prompts its training tasks) instead of the agent's own episodes");
  stage3->add_option("--seed", test->seed, "environment and prompt seed");
  stage3->add_option("--threads", test->threads, "worker threads (0: all cores)");
  stage3->add_option("--out", test->out, "output directory")->required();
  stage3->callback([test] { RunTest(*test); });
}

}  // namespace apb::tool
