#include "rl/loss_curve_loop.h"

#include <cstdio>

#include "common/error.h"
#include "common/rate_window.h"
#include "rl/checkpoint_io.h"
#include "rl/run_schedule.h"

namespace apb::rl {
namespace {

constexpr const char* kFormat = "apb-loss-curve-checkpoint";
constexpr int64_t kFormatVersion = 1;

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
  RateWindow rates(60.0);
  rates.Add(0.0, {static_cast<double>(updates_)});
  RunHooks hooks{
      .position = [&] { return updates_; },
      .advance = [&] {
        losses_.push_back(learner_->Update());
        ++updates_;
      },
      .evaluate = [&] {  // the mean loss over the updates since the previous point
        const int64_t from = curve_.empty() ? 0 : curve_.back().step;
        double sum = 0;
        for (int64_t u = from; u < updates_; ++u) sum += losses_[u];
        curve_.push_back({updates_, {sum / static_cast<double>(updates_ - from)}});
        if (on_eval) on_eval(curve_.back());
      },
      .checkpoint = checkpoint_hook_,
      .report = [&](double secs) {
        const double rate = rates.Add(secs, {static_cast<double>(updates_)})[0];
        const RunProgress p{updates_, config_.updates, secs, rate, 0.0, rate,
                            losses_.empty() ? 0.0 : losses_.back(),
                            curve_.empty() ? nullptr : &curve_.back()};
        if (on_progress) on_progress(p);
      }};
  RunOnSchedule({config_.updates, config_.eval_every, checkpoint_every_, progress_seconds,
                 config_.num_threads},
                hooks);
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
  SaveRunCheckpoint(path, std::string(kFormat), kFormatVersion, run, [&](h5::File& f) {
    WriteUpdates(f, updates_, losses_);
    WriteCurve(f, "loop", curve_, 1);
    learner_->Save(f, "learner");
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
