// apb maml: MAML-TRPO, ANIL or CAVIA (rl/algos/maml.h) meta-trained on a family's training
// distribution (fresh tasks every meta-iteration), then the OOD test protocol
// (rl/algos/maml_adapt.h) on the family's OOD task(s). Presets: data/presets/maml/<name>.toml,
// one section per variant ([maml], [anil], [cavia]). Writes DIR/config.toml, the curve of θ
// (DIR/curve.csv, curve.h5), DIR/policy.h5 and checkpoints as every training command, and at
// the end DIR/meta_train.csv (per meta-iteration: returns before and after the inner step,
// the accepted KL, line-search tries) and DIR/ood_curve.csv (per OOD task and test-time step:
// environment steps spent on the task, mean return of the batch). With --policy FILE it
// meta-trains nothing: it runs the OOD test from FILE's θ (another experiment's meta-training,
// e.g. cheetah-vel's for cheetah-dir), after checking that FILE was meta-trained with this
// run's settings; it writes DIR/config.toml and DIR/ood_curve.csv, the same bits as the OOD
// test of the run that wrote FILE when the test is the same.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>

#include "common/error.h"
#include "rl/algos/maml.h"
#include "rl/algos/maml_adapt.h"
#include "sim/model.h"
#include "sim/registry.h"
#include "tool/commands.h"
#include "tool/preset.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"

namespace apb::tool {
namespace {

constexpr uint64_t kTestSeedSalt = 0x7e57'0016;  // keeps seeds within the seed field's range

struct MamlFlags {
  std::string variant = "maml", preset, out, policy;
  int64_t iterations = 0;
  RunFlags run;
};

// A bundled name means data/presets/maml/<name>.toml.
std::string PresetPath(const std::string& name) {
  if (name.empty() || name.find('/') != std::string::npos || name.ends_with(".toml")) return name;
  const std::string path = sim::DataDir() + "/presets/maml/" + name + ".toml";
  if (!std::filesystem::exists(path))
    throw Error("--preset " + name + ": no " + path + " (bundled: data/presets/maml/*.toml)");
  return path;
}

rl::MamlRunConfig Config(const MamlFlags& f, const CLI::App& cmd) {
  rl::MamlRunConfig config;
  Preset preset = Preset::LoadWithOverrides(PresetPath(f.preset), f.run.sets, f.variant);
  if (!f.preset.empty() && !preset.HasSection(f.variant))
    throw Error("--preset " + preset.source() + ": no [" + f.variant + "] section for --variant " +
                f.variant);
  ApplyPreset(preset, &config, f.variant);
  std::vector<std::string> others;
  for (const char* v : {"maml", "anil", "cavia"})
    if (f.variant != v) others.push_back(v);
  preset.CheckAllKeysUsed(others);
  config.learner.variant = f.variant;  // the section read decides the variant
  auto given = [&](const char* flag) { return cmd.count(flag) > 0; };
  for (const char* flag : {"--start-steps", "--batch"})
    if (given(flag)) throw Error(std::string(flag) + " does not apply to apb maml");
  if (given("--iterations") && given("--steps"))
    throw Error("--iterations and --steps both set the budget: give one");
  if (given("--iterations")) config.loop.steps = f.iterations * 2 * config.loop.rollout_steps;
  if (given("--steps")) config.loop.steps = f.run.steps;
  if (given("--seed")) config.loop.seed = f.run.seed;
  if (given("--eval-every")) config.loop.eval_every = f.run.eval_every;
  if (given("--eval-episodes")) config.loop.eval_episodes = f.run.eval_episodes;
  if (given("--threads")) config.loop.num_threads = f.run.threads;
  if (f.run.checkpoint_every < 0) throw Error("--checkpoint-every must be >= 0");
  if (f.run.overwrite && !f.run.resume.empty())
    throw Error("--overwrite cannot be combined with --resume");
  ValidateFields(config, "apb maml");
  return config;
}

void WriteHistory(const std::string& path, const std::vector<rl::MamlIterationStats>& h) {
  std::ofstream out(path);
  out << "iteration,pre_return,post_return,kl,line_search_tries\n";
  char line[160];
  for (size_t i = 0; i < h.size(); ++i) {
    std::snprintf(line, sizeof line, "%zu,%.6f,%.6f,%.6g,%d\n", i + 1, h[i].pre_return,
                  h[i].post_return, h[i].kl, h[i].line_search_tries);
    out << line;
  }
  if (!out) throw Error("apb maml: cannot write " + path);
}

void OodTest(const rl::MamlRunConfig& config, std::span<const float> theta,
             const std::string& path) {
  std::vector<double> params = config.test.params;
  const std::string& family = config.test.family.empty() ? config.loop.family : config.test.family;
  if (params.empty()) params = sim::GetFamily(family).OodParams();
  std::ofstream out(path);
  out << "param,gradient_steps,env_steps,mean_return\n";
  std::map<double, uint64_t> repeats;  // a task listed again is a fresh draw of its batches
  for (double p : params) {
    const uint64_t seed = config.loop.seed ^ kTestSeedSalt ^ (repeats[p]++ << 40);
    const auto curve = rl::AdaptOnTask(config, theta, p, seed);
    char line[160];
    for (size_t k = 0; k < curve.size(); ++k) {
      std::snprintf(line, sizeof line, "%.6g,%zu,%lld,%.6f\n", p, k,
                    static_cast<long long>(curve[k].env_steps), curve[k].mean_return);
      out << line;
    }
    std::printf("# ood task %s %g: return %.2f before adaptation, %.2f after %zu steps\n", family.c_str(), p,
                curve.front().mean_return, curve.back().mean_return, curve.size() - 1);
  }
  if (!out) throw Error("apb maml: cannot write " + path);
}

// The meta-training record of a policy file: its attribute, or for files written before
// there was one the config.toml beside it (the resolved config of the run that wrote it).
std::string RecordedMetaTraining(const std::string& policy) {
  std::string record = rl::RecordedMetaTraining(policy);
  if (!record.empty()) return record;
  const std::string beside = (std::filesystem::path(policy).parent_path() / "config.toml").string();
  if (!std::filesystem::exists(beside))
    throw Error("--policy " + policy + ": the file records no meta-training (an older apb maml's "
                "file) and there is no " + beside + " beside it to check it against");
  rl::MamlRunConfig recorded;
  Preset preset = Preset::Load(beside);
  ApplyPreset(preset, &recorded, "");
  preset.CheckAllKeysUsed();
  return rl::MetaTrainingToml(recorded);
}

void TestOnly(const MamlFlags& f, const rl::MamlRunConfig& config) {
  RequireSameMetaTraining(f.run, f.policy, RecordedMetaTraining(f.policy),
                          rl::MetaTrainingToml(config),
                          "the preset, --variant, --seed and --set");
  const std::vector<float> theta = rl::LoadMamlTheta(f.policy, config);
  const RunOutput out = RunOutput::For(RunDirectory(f.out, f.run), "maml", config);
  out.BeginUntrained(f.run.overwrite, "ood_curve.csv");
  std::printf("# no meta-training: the OOD test of %s\n", f.policy.c_str());
  OodTest(config, theta, out.dir() + "/ood_curve.csv");
}

void Run(const MamlFlags& f, CLI::App* cmd) {
  const rl::MamlRunConfig config = Config(f, *cmd);
  if (!f.policy.empty()) return TestOnly(f, config);
  const std::unique_ptr<rl::OnPolicyLoop> loop = rl::MakeMamlLoop(config);
  const RunOutput out = RunOutput::For(RunDirectory(f.out, f.run), "maml", config);
  RunWithOutput(*loop, out, f.run);
  const auto& learner = loop->learner_as<rl::MamlLearner>();
  WriteHistory(out.dir() + "/meta_train.csv", learner.history());
  OodTest(config, learner.theta(), out.dir() + "/ood_curve.csv");
}

}  // namespace

void RegisterMaml(CLI::App& app) {
  auto f = std::make_shared<MamlFlags>();
  // environment steps: 5 meta-iterations of the presets' 2 x 200-step rollouts, so that a
  // stopped run loses minutes (the common 10000 is 25 iterations, most of an hour here)
  f->run.checkpoint_every = 2000;
  CLI::App* cmd = app.add_subcommand(
      "maml", "MAML-TRPO / ANIL / CAVIA meta-training, then test-time steps on the OOD task");
  cmd->add_option("--variant", f->variant, "maml, anil or cavia (the preset's section)")
      ->check(CLI::IsMember({"maml", "anil", "cavia"}));
  cmd->add_option("--preset", f->preset,
                  "experiment (data/presets/maml/<name>.toml) or a TOML file");
  cmd->add_option("--iterations", f->iterations, "meta-iterations (each: 2 rollouts)");
  cmd->add_option("--policy", f->policy,
                  "no meta-training: the OOD test of this apb maml policy.h5, meta-trained with "
                  "this run's settings (e.g. cheetah-vel's for --preset cheetah-dir)");
  AddRunFlags(cmd, "environment", &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
