#include "tool/run_output.h"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/cpu_info.h"
#include "common/error.h"
#include "common/file_checks.h"
#include "nn/gemm.h"
#include "storage/curve_file.h"
#include "tool/invocation.h"
#include "tool/preset.h"
#include "tool/progress.h"

namespace apb::tool {
namespace {

// The files a run leaves in its directory; a fresh run must not mix with another's.
const char* const kRunFiles[] = {"command.txt",   "config.toml", "curve.csv",
                                 "curve.h5",      "machines.txt", "checkpoint.h5",
                                 "policy.h5",     "backbone.h5",  "replay_states.h5"};

// The machine's part in a run's results: the CPU and the GEMM kernel decide the last bits.
std::string MachineLine() {
  return std::string("apb ") + APB_VERSION + "; cpu: " + CpuModel() +
         "; gemm: " + nn::GemmKernelName();
}

// Appends one line to DIR/machines.txt for each start or resume: when, at which step, on what.
// A run that moved between machines thus keeps the record of every stretch.
void RecordMachine(const std::string& dir, bool resumed, int64_t step) {
  const std::string path = dir + "/machines.txt";
  std::ostringstream text;
  if (resumed && std::filesystem::exists(path)) {
    RequireRegularFile(path, "--resume " + dir);
    text << std::ifstream(path).rdbuf();
  }
  char when[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  text << when << (resumed ? " resumed at step " : " started at step ") << step << ": "
       << MachineLine() << "\n";
  storage::WriteTextFileAtomically(path, text.str());
}

// Two decimals below 10 per second: a meta-iteration of MAML's 40 tasks can take a minute.
std::string Rate(double per_s) {
  char text[32];
  std::snprintf(text, sizeof text, per_s < 10 ? "%.2f" : "%.0f", per_s);
  return text;
}

std::string ProgressDetail(const rl::RunProgress& p, const std::string& quantity) {
  char detail[160];
  if (quantity != "return") {  // no environment: the rate and the training loss
    std::snprintf(detail, sizeof detail, "%s updates/s  %s %.4g", Rate(p.updates_per_s).c_str(),
                  quantity.c_str(), p.last_loss);
    return detail;
  }
  std::snprintf(detail, sizeof detail, "%.0f env-steps/s  %s updates/s  eval %.1f",
                p.env_steps_per_s, Rate(p.updates_per_s).c_str(),
                p.last_eval ? p.last_eval->Mean() : 0.0);
  return detail;
}

void PrintFinalEvaluation(const rl::TrainingRun& run) {
  const rl::EvalPoint& last = run.curve().back();
  if (run.curve_quantity() != "return") {  // a training loss, not an evaluation
    std::printf("final %s at step %lld: %.6g\n", run.curve_quantity().c_str(),
                static_cast<long long>(last.step), last.Mean());
    return;
  }
  std::printf("final evaluation at step %lld: mean return %.2f over %zu learner(s):",
              static_cast<long long>(last.step), last.Mean(), last.returns.size());
  for (double r : last.returns) std::printf(" %.2f", r);
  std::printf("\n");
}

}  // namespace

RunOutput::RunOutput(std::string dir, std::string command, std::string config_toml,
                     std::string identity_toml, std::string policy_file)
    : dir_(std::move(dir)), command_(std::move(command)), toml_(std::move(config_toml)),
      identity_(std::move(identity_toml)), policy_file_(std::move(policy_file)),
      resume_hint_("--resume " + dir_) {}

rl::RunDescription RunOutput::description() const {
  const std::string head = "command = \"" + command_ + "\"\n";
  return {head + toml_, head + identity_};
}

void RunOutput::Begin(bool resumed, bool overwrite) const {
  BeginWriting(resumed, overwrite, "{config.toml,curve.csv,curve.h5," + policy_file_ + "}");
}

void RunOutput::BeginUntrained(bool overwrite, const std::string& writes) const {
  BeginWriting(/*resumed=*/false, overwrite, "{config.toml," + writes + "}");
  RecordMachine(dir_, /*resumed=*/false, 0);
  std::printf("# machine: %s\n", MachineLine().c_str());
}

void RunOutput::BeginWriting(bool resumed, bool overwrite, const std::string& writes) const {
  if (!resumed) {
    std::vector<std::string> found;
    for (const char* name : kRunFiles)  // a FIFO or device under a run file's name is refused
      if (RequireReplaceable(dir_ + "/" + name, "--out")) found.push_back(name);
    if (!found.empty() && !overwrite) {
      std::string list;
      for (const std::string& f : found) list += (list.empty() ? "" : ", ") + f;
      throw Error("--out " + dir_ + " already holds a run (" + list +
                  "): continue it with --resume " + dir_ +
                  ", replace it with --overwrite, or choose another directory");
    }
    for (const std::string& f : found) std::filesystem::remove(dir_ + "/" + f);
  }
  std::filesystem::create_directories(dir_);
  storage::WriteTextFileAtomically(dir_ + "/config.toml", toml_);
  WriteInvocation(dir_);
  std::printf("%s", toml_.c_str());
  std::printf("# writing %s/%s\n", dir_.c_str(), writes.c_str());
  std::fflush(stdout);
}

void RunOutput::Write(const rl::TrainingRun& run) const {
  storage::Curve c;
  for (const auto& p : run.curve()) {
    c.steps.push_back(p.step);
    c.returns.push_back(p.returns);
  }
  c.attributes = {{"config", toml_},
                  {"command", command_},
                  {"family", run.family()},
                  {"code_version", APB_VERSION},
                  {"machine", MachineLine()}};
  if (run.curve_quantity() != "return") {
    c.quantity = run.curve_quantity();
    c.attributes["quantity"] = c.quantity;
  }
  storage::WriteCurveCsv(dir_ + "/curve.csv", c);
  storage::WriteCurveHdf5(dir_ + "/curve.h5", c);
  run.SavePolicy(dir_ + "/" + policy_file_);
}

void RunWithOutput(rl::TrainingRun& run, const RunOutput& out, const RunFlags& flags) {
  const auto start = std::chrono::steady_clock::now();
  const std::string checkpoint = out.checkpoint_path();
  const bool resumed = !flags.resume.empty();
  if (resumed) {
    if (!std::filesystem::exists(checkpoint)) {
      throw Error("--resume " + flags.resume + ": no checkpoint " + checkpoint +
                  " (the run wrote none yet, or ran with --checkpoint-every 0)");
    }
    run.LoadCheckpoint(checkpoint, out.description());
  }
  out.Begin(resumed, flags.overwrite);
  RecordMachine(out.dir(), resumed, run.step());
  std::printf("# machine: %s\n", MachineLine().c_str());
  if (resumed) {
    std::printf("# resumed from %s at step %lld\n", checkpoint.c_str(),
                static_cast<long long>(run.step()));
  }
  if (flags.checkpoint_every > 0) {
    run.set_checkpoint_hook(flags.checkpoint_every,
                            [&] { run.SaveCheckpoint(checkpoint, out.description()); });
    std::printf("# checkpoint every %lld steps to %s (continue a stopped run with %s)\n",
                static_cast<long long>(flags.checkpoint_every), checkpoint.c_str(),
                out.resume_hint().c_str());
  }
  std::fflush(stdout);
  ProgressLine progress;
  run.Run(
      [&](const rl::RunProgress& p) {
        progress.Update(p.step, p.total, p.seconds, p.steps_per_s, ProgressDetail(p, run.curve_quantity()));
      },
      [&](const rl::EvalPoint&) { out.Write(run); }, 1.0);
  progress.Finish();
  run.WriteFinalFiles(out.dir());
  PrintFinalEvaluation(run);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("time: %.2f s wall; %s\n", wall, run.TimingSummary().c_str());
}

void RequireSameMetaTraining(const RunFlags& flags, const std::string& policy,
                             const std::string& recorded, const std::string& expected,
                             const std::string& what_to_give) {
  if (!flags.resume.empty()) throw Error("--policy runs no meta-training: nothing to --resume");
  const std::string difference = FirstTomlDifference(recorded, expected);
  if (!difference.empty())
    throw Error("--policy " + policy + ": meta-trained with other settings than this run's (" +
                difference + "); give " + what_to_give + " of its run");
}

}  // namespace apb::tool
