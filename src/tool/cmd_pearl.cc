// apb pearl: PEARL meta-training (rl/algos/pearl_loop.h) on a family's task distribution, its
// meta-test on the test tasks (the OOD task) every eval_every iterations, with the progress
// line, DIR/config.toml, curves, checkpoints and --resume of every training command. The
// curve's x-axis is training env steps, its value the last test episode's return (oyster's
// metric); DIR/adaptation.csv has every test episode's return against the env steps on the
// test task, DIR/encoder.h5 the context encoder. Budget and checkpoints count iterations.
// Under `mpirun -np R` the training tasks split over the ranks (docs/distributed.md, "PEARL");
// rank 0 writes the run directory. With --policy FILE it meta-trains nothing: it evaluates FILE
// (another experiment's meta-training, e.g. cheetah-vel's for cheetah-dir) on the test tasks,
// after checking FILE's meta-training settings against this run's, and writes DIR/config.toml
// and DIR/adaptation.csv (one evaluation: the final one of FILE's run, when the test is the same).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "common/error.h"
#include "rl/algos/pearl_loop.h"
#include "rl/test_episodes_file.h"
#include "sim/model.h"
#include "sim/registry.h"
#include "tool/commands.h"
#include "tool/preset.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"
#include "tool/world.h"

namespace apb::tool {
namespace {

constexpr uint64_t kTaskSamplerStream = 0x9ea1'5a3d;

struct PearlFlags {
  std::string preset, out, policy;
  int tasks = 0;  // 0: the preset's `tasks`
  int64_t iterations = 0;
  uint64_t seed = 0;
  int threads = 0;
  RunFlags run;
};

// A bare experiment name means its PEARL preset, data/presets/pearl/<name>.toml.
std::string PearlPresetPath(const std::string& name) {
  const bool path = name.find('/') != std::string::npos ||
                    (name.size() > 5 && name.substr(name.size() - 5) == ".toml");
  if (name.empty() || path) return name;
  const std::string bundled = sim::DataDir() + "/presets/pearl/" + name + ".toml";
  if (!std::filesystem::exists(bundled))
    throw Error("--preset " + name + ": no PEARL preset " + bundled);
  return bundled;
}

// The resolved config of a run: the preset, its overrides and flags, the training tasks drawn.
rl::PearlRunConfig Resolve(PearlFlags& f, CLI::App* cmd) {
  rl::PearlRunConfig config;
  int preset_tasks = 0;
  {
    Preset preset = Preset::LoadWithOverrides(PearlPresetPath(f.preset), f.run.sets, "");
    ApplyPreset(preset, &config);
    preset.Get("tasks", &preset_tasks);  // how many training tasks to draw
    preset.CheckAllKeysUsed();
  }
  auto given = [&](const char* flag) { return cmd->count(flag) > 0; };
  if (given("--iterations")) config.loop.iterations = f.iterations;
  if (given("--seed")) config.loop.seed = f.seed;
  if (given("--threads")) config.loop.num_threads = f.threads;
  const int tasks = given("--tasks") ? f.tasks : preset_tasks;
  if (tasks < 0 || tasks > 4096)
    throw Error("--tasks " + std::to_string(tasks) + ": must be in [1, 4096]");
  if (tasks > 0) {  // drawn from the family's training distribution with the run's seed
    Rng rng(config.loop.seed, kTaskSamplerStream);
    config.loop.params = sim::GetFamily(config.loop.family).SampleTrainParams(tasks, rng);
  }
  if (config.loop.test_params.empty()) {
    config.loop.test_params = sim::GetFamily(config.loop.TestFamily()).OodParams();
  }
  ValidateFields(config, "apb pearl");
  return config;
}

// --policy: no meta-training, the evaluation of a trained policy on this run's test tasks.
void TestOnly(const PearlFlags& f, const rl::PearlRunConfig& config) {
  if (World().size() > 1) throw Error("--policy runs on one process, not under mpirun");
  RequireSameMetaTraining(f.run, f.policy, rl::PearlLearner::RecordedMetaTraining(f.policy),
                          rl::PearlMetaTrainingToml(config),
                          "the preset, --seed, --tasks and --set");
  const RunOutput out = RunOutput::For(RunDirectory(f.out, f.run), "pearl", config);
  out.BeginUntrained(f.run.overwrite, "adaptation.csv");
  std::printf("# no meta-training: the test of %s\n", f.policy.c_str());
  const rl::PearlTestResult test = rl::TestPearlPolicy(config, f.policy);
  const std::string& family = config.loop.TestFamily();
  const std::vector<double>& params = config.loop.test_params;  // resolved: never empty
  rl::WriteTestEpisodesCsv(out.dir() + "/adaptation.csv", {test.last}, params,
                           config.loop.eval_episodes, sim::GetFamily(family).Horizon(),
                           {test.returns}, "apb pearl");
  for (size_t t = 0; t < params.size(); ++t)
    std::printf("# test task %s %g: last of %d episodes %.2f\n", family.c_str(), params[t],
                config.loop.eval_episodes, test.last.returns[t]);
}

void Run(PearlFlags& f, CLI::App* cmd) {
  const rl::PearlRunConfig config = Resolve(f, cmd);
  if (!f.policy.empty()) return TestOnly(f, config);
  dist::Communicator& world = World();
  const RunFlags& run = f.run;
  rl::PearlLoop loop(config, &world);
  if (world.rank() > 0) {
    // the other ranks collect their tasks and take part in the sums, and in the checkpoint's
    // load and saves that rank 0's RunWithOutput makes (rank 0 reads and writes the file)
    if (!run.resume.empty()) loop.LoadCheckpoint("", {});
    if (run.checkpoint_every > 0)
      loop.set_checkpoint_hook(run.checkpoint_every, [&] { loop.SaveCheckpoint("", {}); });
    loop.Run({});
    return;
  }
  const RunOutput out = RunOutput::For(RunDirectory(f.out, run), "pearl", config);
  if (world.size() > 1)
    std::printf("# %d MPI ranks, %lld of %zu training tasks on rank 0 (it writes the run "
                "directory)\n", world.size(), static_cast<long long>(loop.learner().block().size()),
                config.loop.params.size());
  RunWithOutput(loop, out, run);
}

}  // namespace

void RegisterPearl(CLI::App& app) {
  auto f = std::make_shared<PearlFlags>();
  f->run.checkpoint_every = 10;  // iterations
  CLI::App* cmd = app.add_subcommand("pearl", "PEARL meta-training and its meta-test on the OOD task");
  cmd->add_option("--preset", f->preset,
                  "experiment (data/presets/pearl/<name>.toml) or TOML file; top-level loop keys, "
                  "[pearl], [sac], and `tasks` (training tasks drawn)");
  cmd->add_option("--tasks", f->tasks, "training tasks drawn from the family (oyster's count or 30)");
  cmd->add_option("--iterations", f->iterations, "meta-training iterations (the budget)");
  cmd->add_option("--seed", f->seed, "seed of tasks, networks, data and evaluation");
  cmd->add_option("--threads", f->threads, "worker threads (0: all cores)");
  cmd->add_option("--policy", f->policy,
                  "no meta-training: test this apb pearl policy.h5 (actor and encoder), "
                  "meta-trained with this run's settings, on this run's test tasks");
  cmd->add_option("--set", f->run.sets, "preset override key=value (repeatable)");
  AddOutputFlags(cmd, &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
