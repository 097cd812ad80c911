#include "rl/loss_curve_loop.h"

#include <chrono>
#include <cstdio>
#include <optional>

#include <oneapi/tbb/global_control.h>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/rate_window.h"
#include "rl/checkpoint_io.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kFormat = "apb-loss-curve-checkpoint";
constexpr int64_t kFormatVersion = 1;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

}  // namespace

void LossCurveConfig::Validate() const {
  if (updates < 1) throw Error("loss-curve run: updates must be >= 1");
  if (eval_every < 1) throw Error("loss-curve run: eval_every must be >= 1");
  if (num_threads < 0) throw Error("loss-curve run: threads must be >= 0 (0: all cores)");
}

LossCurveLoop::LossCurveLoop(const LossCurveConfig& config, std::unique_ptr<LossLearner> learner)
    : config_(config), column_{0.0}, learner_(std::move(learner)) {
  config_.Validate();
  APB_CHECK(learner_ != nullptr);
}

LossCurveLoop::~LossCurveLoop() = default;

void LossCurveLoop::Run(const std::function<void(const RunProgress&)>& on_progress,
                        const std::function<void(const EvalPoint&)>& on_eval,
                        double progress_seconds) {
  std::optional<tbb::global_control> thread_limit;
  if (config_.num_threads > 0)
    thread_limit.emplace(tbb::global_control::max_allowed_parallelism, config_.num_threads);
  const auto t0 = Clock::now();
  auto last_report = t0;
  const int64_t start = updates_;
  RateWindow rates(60.0);
  rates.Add(0.0, {static_cast<double>(updates_)});
  auto report = [&] {
    const double rate = rates.Add(Seconds(t0), {static_cast<double>(updates_)})[0];
    const RunProgress p{updates_,  config_.updates, Seconds(t0), rate, 0.0, rate,
                        losses_.empty() ? 0.0 : losses_.back(),
                        curve_.empty() ? nullptr : &curve_.back()};
    if (on_progress) on_progress(p);
  };
  while (updates_ < config_.updates) {
    losses_.push_back(learner_->Update());
    ++updates_;
    if (updates_ % config_.eval_every == 0 || updates_ == config_.updates) {
      // the mean over the updates since the previous point
      const int64_t from = curve_.empty() ? 0 : curve_.back().step;
      double sum = 0;
      for (int64_t u = from; u < updates_; ++u) sum += losses_[u];
      curve_.push_back({updates_, {sum / static_cast<double>(updates_ - from)}});
      if (on_eval) on_eval(curve_.back());
    }
    if (checkpoint_every_ > 0 && updates_ % checkpoint_every_ == 0 && checkpoint_hook_)
      checkpoint_hook_();
    if (Seconds(last_report) >= progress_seconds) {
      last_report = Clock::now();
      report();
    }
  }
  if (checkpoint_every_ > 0 && updates_ > start && updates_ % checkpoint_every_ != 0 &&
      checkpoint_hook_)
    checkpoint_hook_();
  report();
}

std::string LossCurveLoop::TimingSummary() const {
  char line[160];
  std::snprintf(line, sizeof line, "learning %.2f s (%lld updates)", learner_->LearningSeconds(),
                static_cast<long long>(updates_));
  return line;
}

// ---- checkpoints ----
// Layout (format "apb-loss-curve-checkpoint"; attributes run, identity, code_version):
//   loop/updates (1); loop/losses (updates); loop/curve_steps (m), loop/curve_returns (m x 1)
//   learner/...

void LossCurveLoop::SaveCheckpoint(const std::string& path, const RunDescription& run) const {
  WriteAtomically(path, [&](const std::string& tmp) {
    h5::File f = h5::File::Create(tmp);
    WriteRunHeader(f, std::string(kFormat), kFormatVersion, run);
    WriteUpdates(f, updates_, losses_);
    WriteCurve(f, "loop", curve_, 1);
    learner_->Save(f, "learner");
    f.Close();
  });
}

void LossCurveLoop::LoadCheckpoint(const std::string& path, const RunDescription& run) {
  const h5::File f = OpenRunCheckpoint(path, kFormat, kFormatVersion, run,
                                       "not a checkpoint of a loss-curve run (apb meta-dt)");
  std::vector<double> losses;
  const int64_t updates = ReadUpdates(f, config_.updates, &losses);
  std::vector<EvalPoint> curve = ReadCurve(f, "loop", 1);
  learner_->Load(f, "learner");
  updates_ = updates;
  losses_ = std::move(losses);
  curve_ = std::move(curve);
}

}  // namespace apb::rl
