// apb varibad: VariBAD meta-training (rl/algos/varibad.h) on one task family: --tasks task
// slots, each drawing a fresh training task every iteration (one BAMDP meta-episode of
// rollout_steps steps), one shared policy and belief encoder. Presets: data/presets/varibad/
// (`--preset cheetah-vel`), keys of [varibad]. Every evaluation runs consecutive episodes with
// the belief carried across them, on the initial training tasks (the curve) and on the test
// tasks: test_params, by default the OOD task(s) of test_family (by default `family`). Writes
// DIR/config.toml, after every evaluation DIR/curve.csv, DIR/curve.h5 and DIR/policy.h5 (the
// policy, the VAE with its belief encoder, the input normalisers and the config), and at the end
// DIR/adaptation.csv (the test's episodes, rl/test_episodes_file.h) and DIR/eval_episodes.csv
// (the training tasks' episodes one by one; the curve is their mean).
#include <cstdio>
#include <memory>
#include <string>

#include "common/error.h"
#include "rl/algos/varibad.h"
#include "sim/model.h"
#include "sim/registry.h"
#include "tool/commands.h"
#include "tool/preset.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"

namespace apb::tool {
namespace {

struct VaribadFlags {
  std::string preset, family, out;
  int tasks = 16;
  RunFlags run;
};

constexpr uint64_t kTaskSamplerStream = 0x7a5c'7ab0;

// A bare experiment name is a file of data/presets/varibad/ (apart from the APB presets of
// data/presets/, whose sections are other commands').
std::string PresetPath(const std::string& name) {
  const bool path = name.find('/') != std::string::npos ||
                    (name.size() > 5 && name.ends_with(".toml"));
  return name.empty() || path ? name : sim::DataDir() + "/presets/varibad/" + name + ".toml";
}

// The last test's episodes, in order, averaged over the test tasks (adaptation.csv has them all).
void PrintLastTest(const rl::OnPolicyLoop& loop) {
  if (loop.test_returns().empty()) return;
  const std::vector<double>& r = loop.test_returns().back();
  const rl::OnPolicyConfig& c = loop.config();
  const size_t tasks = c.test_params.size(), episodes = r.size() / tasks;
  std::printf("test at step %lld on %s, mean over %zu task(s), episodes 1-%zu:",
              static_cast<long long>(loop.step()),
              c.TestFamily().c_str(), tasks, episodes);
  for (size_t e = 0; e < episodes; ++e) {
    double sum = 0.0;
    for (size_t t = 0; t < tasks; ++t) sum += r[t * episodes + e];
    std::printf(" %.2f", sum / static_cast<double>(tasks));
  }
  std::printf("\n");
}

void Run(const VaribadFlags& f, CLI::App* cmd) {
  rl::VaribadRunConfig config;
  config.loop.family = "cheetah-vel";
  config.loop.envs_per_learner = 1;
  config.loop.rollout_steps = 400;  // two 200-step episodes of one task
  config.loop.resample_tasks = true;
  config.loop.steps = 400 * 100;
  config.loop.eval_every = 400 * 25;
  config.loop.eval_episodes = 2;
  config.varibad.buffer_trajectories = 1000;  // the presets' reduction (10 000 x 400 steps: 0.75 GB)
  {
    Preset preset = Preset::LoadWithOverrides(PresetPath(f.preset), f.run.sets, "varibad");
    ApplyPreset(preset, &config, "varibad");
    preset.CheckAllKeysUsed();
  }
  auto given = [&](const char* flag) { return cmd->count(flag) > 0; };
  if (given("--family")) config.loop.family = f.family;
  if (given("--steps")) config.loop.steps = f.run.steps;
  if (given("--seed")) config.loop.seed = f.run.seed;
  if (given("--eval-every")) config.loop.eval_every = f.run.eval_every;
  if (given("--eval-episodes")) config.loop.eval_episodes = f.run.eval_episodes;
  if (given("--threads")) config.loop.num_threads = f.run.threads;
  if (given("--batch")) config.varibad.vae.batch = f.run.batch;
  if (given("--start-steps")) throw Error("--start-steps: apb varibad has no random phase");
  if (f.tasks < 1 || f.tasks > 4096)
    throw Error("--tasks " + std::to_string(f.tasks) + ": must be in [1, 4096]");
  if (given("--tasks") || config.loop.params.size() <= 1) {
    Rng rng(config.loop.seed, kTaskSamplerStream);
    config.loop.params = sim::GetFamily(config.loop.family).SampleTrainParams(f.tasks, rng);
  }
  if (config.loop.test_params.empty()) {
    config.loop.test_params = sim::GetFamily(config.loop.TestFamily()).OodParams();
  }
  ValidateFields(config, "apb varibad");
  const std::unique_ptr<rl::OnPolicyLoop> loop = rl::MakeVaribadLoop(config);
  RunWithOutput(*loop, RunOutput::For(RunDirectory(f.out, f.run), "varibad", config), f.run);
  PrintLastTest(*loop);
}

}  // namespace

void RegisterVaribad(CLI::App& app) {
  auto f = std::make_shared<VaribadFlags>();
  CLI::App* cmd = app.add_subcommand("varibad", "VariBAD meta-training (belief VAE + PPO)");
  cmd->add_option("--preset", f->preset,
                  "experiment (data/presets/varibad: cheetah-vel, cheetah-dir, ant-dir, ant-goal, "
                  "walker-rand-params, hopper-rand-params) or TOML file; keys of [varibad]");
  cmd->add_option("--family", f->family, "task family (default cheetah-vel)");
  cmd->add_option("--tasks", f->tasks, "task slots, fresh training tasks every iteration (16)");
  AddRunFlags(cmd, "task slot", &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
