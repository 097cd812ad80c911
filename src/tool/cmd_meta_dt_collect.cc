// apb meta-dt collect: Meta-DT's stage 0 as one resumable command (rl/algos/meta_dt_data.h,
// docs/meta_dt.md). Into --out DIR:
//   DIR/sac/          the apb sac run of every training task in lockstep (curve, checkpoint.h5),
//                     with DIR/sac/policies/step-N.h5 at every evaluation (the checkpoints the
//                     medium one is chosen from) and DIR/sac/finished.txt once it is done;
//   DIR/medium.h5     every task's medium checkpoint in one policy file (learner K: task K's),
//                     with the choices (steps, returns) as attributes;
//   DIR/data/task-K.h5  one dataset per task, medium.h5's learner K with sampled actions: the
//                     directory stages 1 and 2 read (`apb meta-dt world-model --data DIR/data`);
//   DIR/medium.csv    per task the chosen checkpoint and its dataset's returns.
// `apb meta-dt --resume DIR` continues a stopped run: the SAC stage from its checkpoint, then
// the datasets not yet written (each is renamed into place only when complete). A run with
// medium.h5 needs no SAC stage: `--medium FILE` (a kept medium.h5 of the same preset and
// budget, as scripts/reproduce keeps it) gives the datasets again, the same bits, in seconds.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "common/error.h"
#include "rl/algos/meta_dt_data.h"
#include "rl/collect.h"
#include "rl/collect_actor.h"
#include "sim/registry.h"
#include "storage/curve_file.h"
#include "storage/dataset.h"
#include "storage/hdf5.h"
#include "tool/commands.h"
#include "tool/invocation.h"
#include "tool/preset.h"
#include "tool/run_flags.h"
#include "tool/run_output.h"

namespace apb::tool {
namespace {

constexpr uint64_t kTaskSamplerStream = 0x7a5c'0d70;  // the training tasks' draw
constexpr uint64_t kDataSeedStream = 0xda7a'0000;     // + task: its dataset's seed

struct DataFlags {
  std::string preset, out, medium;
  std::vector<std::string> sets;
  bool reduced = false;
  int64_t sac_steps = 0;
  int threads = 0;
  RunFlags run;  // --checkpoint-every, --resume, --overwrite
};

// A training run that also keeps its policy file at every evaluation, before the run's own
// files of that evaluation are written: a curve point never lacks its policy.
class SnapshotRun final : public rl::TrainingRun {
 public:
  SnapshotRun(rl::TrainingRun& run, std::string dir) : run_(run), dir_(std::move(dir)) {}
  static std::string Path(const std::string& sac_dir, int64_t step) {
    return sac_dir + "/policies/step-" + std::to_string(step) + ".h5";
  }
  void Run(const std::function<void(const rl::RunProgress&)>& on_progress,
           const std::function<void(const rl::EvalPoint&)>& on_eval,
           double progress_seconds) override {
    std::filesystem::create_directories(dir_ + "/policies");
    run_.Run(on_progress, [&](const rl::EvalPoint& p) {
      run_.SavePolicy(Path(dir_, p.step));
      if (on_eval) on_eval(p);
    }, progress_seconds);
  }
  int64_t step() const override { return run_.step(); }
  int64_t total_steps() const override { return run_.total_steps(); }
  const std::vector<rl::EvalPoint>& curve() const override { return run_.curve(); }
  const std::string& family() const override { return run_.family(); }
  const std::vector<double>& params() const override { return run_.params(); }
  void SaveCheckpoint(const std::string& path, const rl::RunDescription& d) const override {
    run_.SaveCheckpoint(path, d);
  }
  void LoadCheckpoint(const std::string& path, const rl::RunDescription& d) override {
    run_.LoadCheckpoint(path, d);
  }
  void set_checkpoint_hook(int64_t every, std::function<void()> hook) override {
    run_.set_checkpoint_hook(every, std::move(hook));
  }
  void SavePolicy(const std::string& path) const override { run_.SavePolicy(path); }
  void WriteFinalFiles(const std::string& dir) const override { run_.WriteFinalFiles(dir); }
  std::string TimingSummary() const override { return run_.TimingSummary(); }

 private:
  rl::TrainingRun& run_;
  std::string dir_;
};

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The preset's [collect] table with the flags over it: the SAC budget and the drawn tasks.
rl::MetaDtDataConfig ResolveConfig(const DataFlags& f, const CLI::App& cmd) {
  rl::MetaDtDataConfig c;
  {
    Preset preset = Preset::LoadWithOverrides(MetaDtPresetPath(f.preset), f.sets, "collect");
    ApplyPreset(preset, &c, "collect");
    preset.CheckAllKeysUsed({"meta_dt"});  // stages 1 and 2's
  }
  if (f.reduced) {
    if (c.reduced_sac_steps == 0)
      throw Error("meta-dt collect: --reduced: the preset has no collect.reduced_sac_steps");
    c.sac_steps = c.reduced_sac_steps;
  }
  if (cmd.count("--sac-steps")) c.sac_steps = f.sac_steps;
  if (c.params.empty()) {  // drawn from the family's training distribution with the seed
    Rng rng(c.seed, kTaskSamplerStream);
    c.params = sim::GetFamily(c.family).SampleTrainParams(c.tasks, rng);
  }
  c.tasks = static_cast<int>(c.params.size());
  ValidateFields(c, "apb meta-dt collect");
  return c;
}

// A fresh run: refuses a directory with another stage-0 run's files unless --overwrite.
void BeginFresh(const std::string& dir, bool overwrite) {
  const char* const names[] = {"config.toml", "identity.toml", "medium.csv", "medium.h5", "sac",
                               "data"};
  std::vector<std::string> found;
  for (const char* n : names)
    if (std::filesystem::exists(dir + "/" + n)) found.push_back(n);
  if (!found.empty() && !overwrite) {
    std::string list;
    for (const std::string& n : found) list += (list.empty() ? "" : ", ") + n;
    throw Error("meta-dt collect: --out " + dir + " already holds a run (" + list +
                "): continue it with --resume " + dir + ", replace it with --overwrite, or "
                "choose another directory");
  }
  for (const std::string& n : found) std::filesystem::remove_all(dir + "/" + n);
}

// The SAC stage, resumed from its checkpoint where one exists; skipped once finished.
void RunSacStage(const rl::MetaDtDataConfig& c, const DataFlags& f, const std::string& dir) {
  const std::string sac_dir = dir + "/sac", finished = sac_dir + "/finished.txt";
  if (std::filesystem::exists(finished)) {
    const std::string done = ReadText(finished);
    if (done != std::to_string(c.sac_steps) + "\n")
      throw Error("meta-dt collect: the SAC stage in " + sac_dir + " finished after " +
                  done.substr(0, done.find('\n')) + " steps, not the " +
                  std::to_string(c.sac_steps) + " asked for (start a new run)");
    std::printf("# %s: the SAC stage is done\n", finished.c_str());
    return;
  }
  const rl::SacRunConfig config = rl::MetaDtSacConfig(c, c.params, c.sac_steps, f.threads);
  ValidateFields(config, "apb meta-dt collect (sac)");
  const std::unique_ptr<rl::OffPolicyLoop> loop = rl::MakeSacLoop(config);
  SnapshotRun run(*loop, sac_dir);
  RunFlags flags = f.run;
  flags.resume.clear();
  if (!f.run.resume.empty() && std::filesystem::exists(sac_dir + "/checkpoint.h5")) {
    flags.resume = sac_dir;
  } else {
    flags.overwrite = true;  // a fresh run, or one stopped before its first checkpoint
  }
  RunWithOutput(run,
                RunOutput::For(sac_dir, "meta-dt collect (sac)", config)
                    .set_resume_hint("apb meta-dt --resume " + dir),
                flags);
  storage::WriteTextFileAtomically(finished, std::to_string(loop->step()) + "\n");
}

struct TaskChoice {
  int64_t step = 0;
  double ret = 0, first = 0, final = 0, target = 0;
  std::string policy;
};

std::vector<TaskChoice> ChooseCheckpoints(const rl::MetaDtDataConfig& c,
                                          const std::string& sac_dir) {
  const storage::Curve curve = storage::ReadCurveHdf5(sac_dir + "/curve.h5");
  std::vector<TaskChoice> out;
  for (int k = 0; k < c.tasks; ++k) {
    std::vector<double> returns;
    for (const auto& point : curve.returns) returns.push_back(point.at(k));
    const rl::MediumCheckpoint m = rl::ChooseMediumCheckpoint(returns);
    TaskChoice t{curve.steps[m.index], returns[m.index], returns.front(), returns.back(),
                 m.target, SnapshotRun::Path(sac_dir, curve.steps[m.index])};
    if (!std::filesystem::exists(t.policy))
      throw Error("meta-dt collect: " + t.policy + " is missing (the checkpoint of step " +
                  std::to_string(t.step) + " in " + sac_dir + "/curve.h5)");
    out.push_back(t);
  }
  return out;
}

constexpr char kMediumChoices[] = "medium_choices";    // attribute: per task one line
constexpr char kMediumSacSteps[] = "medium_sac_steps";  // attribute: the SAC stage's steps
constexpr char kMediumIdentity[] = "medium_identity";   // attribute: the run's identity.toml

// Each task's medium checkpoint into one policy file, learner k = task k's, the choices as a
// text attribute (a line "step,return,first,final,target" per task, exact doubles), with the
// run's identity and SAC budget, which a run from the file must share.
void WriteMediumFile(const std::vector<TaskChoice>& choice, int64_t sac_steps,
                     const std::string& identity, const std::string& path) {
  std::vector<std::string> sources;
  std::ostringstream lines;
  lines.precision(17);
  for (const TaskChoice& t : choice) {
    sources.push_back(t.policy);
    lines << t.step << "," << t.ret << "," << t.first << "," << t.final << "," << t.target
          << "\n";
  }
  rl::WriteSacLearnerPicks(sources, path, [&](h5::File& f) {
    f.WriteAttribute("/", kMediumSacSteps, sac_steps);
    f.WriteAttribute("/", kMediumIdentity, identity);
    f.WriteAttribute("/", kMediumChoices, lines.str());
  });
}

// The choices of a medium.h5 of a run of this identity and SAC budget; throws naming the file.
std::vector<TaskChoice> ReadMediumFile(const rl::MetaDtDataConfig& c, const std::string& identity,
                                       const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  if (f.ReadStringAttribute("/", kMediumIdentity) != identity)
    throw Error("meta-dt collect: " + path + " comes from a stage-0 run of other settings than "
                "this one's (its attribute " + kMediumIdentity + " is not this run's "
                "identity.toml: another preset, seed or task list)");
  const int64_t steps = f.ReadIntAttribute("/", kMediumSacSteps);
  if (steps != c.sac_steps)
    throw Error("meta-dt collect: the medium checkpoints in " + path + " were chosen from a SAC "
                "stage that finished after " + std::to_string(steps) + " steps, not the " +
                std::to_string(c.sac_steps) + " asked for (start a new run)");
  std::istringstream lines(f.ReadStringAttribute("/", kMediumChoices));
  std::vector<TaskChoice> out;
  std::string line;
  while (std::getline(lines, line)) {
    TaskChoice t;
    char comma[4];
    std::istringstream row(line);
    if (!(row >> t.step >> comma[0] >> t.ret >> comma[1] >> t.first >> comma[2] >> t.final >>
          comma[3] >> t.target) || std::string(comma, 4) != ",,,,")
      f.Fail("/", std::string("attribute '") + kMediumChoices + "': a bad line '" + line + "'");
    t.policy = path;
    out.push_back(t);
  }
  if (out.size() != c.params.size())
    f.Fail("/", std::string("attribute '") + kMediumChoices + "' has " +
                    std::to_string(out.size()) + " lines for " + std::to_string(c.tasks) +
                    " tasks");
  return out;
}

std::string TaskFile(const std::string& dir, int k, int tasks) {
  const int width = std::max<int>(3, std::to_string(tasks - 1).size());
  std::string n = std::to_string(k);
  return dir + "/data/task-" + std::string(width - n.size(), '0') + n + ".h5";
}

void WriteTaskDataset(const rl::MetaDtDataConfig& c, const TaskChoice& t, int k, int threads,
                      const std::string& path) {
  rl::LoadedCollectActor actor = rl::LoadCollectActor(t.policy, {.learner = k});
  rl::CollectConfig cc;
  cc.family = c.family;
  cc.param = c.params[k];
  cc.transitions = static_cast<int64_t>(c.episodes) * c.horizon;
  cc.horizon = c.horizon;
  cc.num_envs = rl::CollectEnvsFor(c.episodes);
  cc.seed = Rng(c.seed, kDataSeedStream + k).NextU64() >> 11;  // within a preset's seed range
  cc.num_threads = threads;
  // without the run's directory: the same dataset wherever medium.h5 is rolled out again
  cc.policy_source = "medium.h5 (sac) learner " + std::to_string(k) + ", sampled actions: the "
                     "checkpoint of SAC step " + std::to_string(t.step);
  cc.never_terminate = true;
  storage::DatasetOptions options;
  options.append.chunk_rows = std::min<int64_t>(options.append.chunk_rows, cc.transitions);
  storage::DatasetInfo info{cc.family, cc.param, cc.seed, cc.policy_source, cc.horizon,
                            APB_VERSION, actor.actor->obs_dim(), actor.actor->act_dim()};
  auto writer = storage::DatasetWriter::Create(path, info, options);
  rl::Collect(*actor.actor, cc, writer.get());
  writer->Close();
}

// mean, min and max of a dataset's episode returns
std::vector<double> EpisodeReturnStats(const storage::Dataset& d) {
  std::vector<double> returns;
  for (size_t e = 0; e < d.episode_starts.size(); ++e) {
    const int64_t end = e + 1 < d.episode_starts.size() ? d.episode_starts[e + 1] : d.size();
    double r = 0.0;
    for (int64_t i = d.episode_starts[e]; i < end; ++i) r += d.rewards[i];
    returns.push_back(r);
  }
  double sum = 0.0;
  for (double r : returns) sum += r;
  return {sum / returns.size(), *std::min_element(returns.begin(), returns.end()),
          *std::max_element(returns.begin(), returns.end())};
}

void Run(const DataFlags& f, const CLI::App& cmd) {
  const rl::MetaDtDataConfig c = ResolveConfig(f, cmd);
  const std::string dir = RunDirectory(f.out, f.run);
  const std::string header = "resolved configuration of an apb meta-dt collect run";
  const std::string identity = ConfigToToml(c, header, /*identity_only=*/true);
  if (!f.medium.empty()) {  // before the directory is touched: a new run of the file's tasks
    if (!f.run.resume.empty())
      throw Error("meta-dt collect: --medium starts a new run, not --resume");
    ReadMediumFile(c, identity, f.medium);
  }
  if (f.run.resume.empty()) {
    BeginFresh(dir, f.run.overwrite);
  } else if (!std::filesystem::exists(dir + "/identity.toml")) {
    throw Error("--resume " + dir + ": no " + dir + "/identity.toml (not a meta-dt collect run)");
  } else if (ReadText(dir + "/identity.toml") != identity) {
    throw Error("--resume " + dir + ": the preset or flags differ from the run's (" + dir +
                "/identity.toml)");
  }
  std::filesystem::create_directories(dir + "/data");
  storage::WriteTextFileAtomically(dir + "/config.toml", ConfigToToml(c, header));
  storage::WriteTextFileAtomically(dir + "/identity.toml", identity);
  WriteInvocation(dir);
  const std::string medium = dir + "/medium.h5";
  if (!f.medium.empty()) {  // checked above
    std::filesystem::copy_file(f.medium, medium + ".partial",
                               std::filesystem::copy_options::overwrite_existing);
    std::filesystem::rename(medium + ".partial", medium);
  }
  if (std::filesystem::exists(medium)) {
    std::printf("# %s: the medium checkpoints are chosen (no SAC stage needed)\n",
                medium.c_str());
  } else {
    RunSacStage(c, f, dir);
    WriteMediumFile(ChooseCheckpoints(c, dir + "/sac"), c.sac_steps, identity, medium);
  }
  const std::vector<TaskChoice> choice = ReadMediumFile(c, identity, medium);
  std::string csv =
      "task,param,checkpoint_step,checkpoint_return,first_return,final_return,target_return,"
      "data_mean_return,data_min_return,data_max_return\n";
  std::printf("task  param  medium step  its return (first, final)  data return mean [min, max]\n");
  for (int k = 0; k < c.tasks; ++k) {
    const std::string path = TaskFile(dir, k, c.tasks);
    if (!std::filesystem::exists(path)) WriteTaskDataset(c, choice[k], k, f.threads, path);
    const std::vector<double> s = EpisodeReturnStats(storage::ReadDataset(path));
    const TaskChoice& t = choice[k];
    std::ostringstream row;
    row.precision(10);
    row << k << "," << c.params[k] << "," << t.step << "," << t.ret << "," << t.first << ","
        << t.final << "," << t.target << "," << s[0] << "," << s[1] << "," << s[2] << "\n";
    csv += row.str();
    std::printf("%4d  %5.3g  %11lld  %10.2f (%.2f, %.2f)  %.2f [%.2f, %.2f]\n", k, c.params[k],
                static_cast<long long>(t.step), t.ret, t.first, t.final, s[0], s[1], s[2]);
  }
  storage::WriteTextFileAtomically(dir + "/medium.csv", csv);
  std::printf("wrote %s/data (%d datasets of %d episodes x %d steps) and %s/medium.csv\n",
              dir.c_str(), c.tasks, c.episodes, c.horizon, dir.c_str());
}

}  // namespace

void RegisterMetaDtCollect(CLI::App& meta_dt) {
  auto f = std::make_shared<DataFlags>();
  CLI::App* cmd = meta_dt.add_subcommand(
      "collect", "stage 0: one SAC per training task, then each task's medium dataset");
  cmd->add_option("--preset", f->preset,
                  "experiment (data/presets/meta_dt) or TOML file; keys of [collect]");
  cmd->add_option("--set", f->sets, "preset override key=value (below [collect])");
  cmd->add_flag("--reduced", f->reduced, "the preset's reduced SAC budget (reduced_sac_steps)");
  cmd->add_option("--sac-steps", f->sac_steps, "SAC steps per task (default: the preset's)");
  cmd->add_option("--medium", f->medium,
                  "no SAC stage: the datasets from this medium.h5 of an earlier run of the same "
                  "preset and budget (its medium checkpoints)");
  cmd->add_option("--threads", f->threads, "worker threads (0: all cores)");
  AddOutputFlags(cmd, &f->run);
  cmd->add_option("--out", f->out, "output directory (required unless --resume)");
  cmd->callback([f, cmd] { Run(*f, *cmd); });
}

}  // namespace apb::tool
