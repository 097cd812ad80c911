#include "rl/offline_loop.h"

#include <cstdio>

#include "common/error.h"
#include "common/rate_window.h"
#include "rl/checkpoint_io.h"
#include "rl/run_schedule.h"

namespace apb::rl {
namespace {

constexpr uint64_t kEvalSeedSalt = 0x5eed'e7a1'0000'0003ULL;
constexpr const char* kFormat = "apb-offline-checkpoint";
constexpr int64_t kFormatVersion = 1;

}  // namespace

void OfflineConfig::Validate() const { ValidateFields(*this, "offline run"); }

OfflineLoop::OfflineLoop(const OfflineConfig& config, std::unique_ptr<OfflineLearner> learner)
    : config_(config), learner_(std::move(learner)) {
  config_.Validate();
  APB_CHECK(learner_ != nullptr);
  evaluator_ = std::make_unique<Evaluator>(
      config_.family, config_.params,
      EvalProtocol{.episodes = config_.eval_episodes, .horizon = config_.eval_horizon},
      config_.seed ^ kEvalSeedSalt, config_.num_threads);
}

OfflineLoop::~OfflineLoop() = default;

EvalPoint OfflineLoop::Evaluate() { return evaluator_->Run(*learner_, updates_); }

const std::vector<double>& OfflineLoop::last_episode_returns() const {
  return evaluator_->episode_returns();
}

void OfflineLoop::Run(const std::function<void(const RunProgress&)>& on_progress,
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
      .evaluate = AppendTo(curve_, [&] { return Evaluate(); }, on_eval),
      .checkpoint = checkpoint_hook_,
      .report = [&](double secs) {
        const double rate = rates.Add(secs, {static_cast<double>(updates_)})[0];
        const RunProgress p{updates_, config_.updates, secs, rate, 0.0,
                            rate * static_cast<double>(config_.params.size()),
                            losses_.empty() ? 0.0 : losses_.back(),
                            curve_.empty() ? nullptr : &curve_.back()};
        if (on_progress) on_progress(p);
      },
      .evaluate_first = updates_ == 0};
  eval_seconds_ += RunOnSchedule({config_.updates, config_.eval_every, checkpoint_every_,
                                  progress_seconds, config_.num_threads},
                                 hooks);
}

void OfflineLoop::SavePolicy(const std::string& path) const {
  learner_->SavePolicy(path, config_.family, config_.params);
}

std::string OfflineLoop::TimingSummary() const {
  char line[256];
  std::snprintf(line, sizeof line, "learning %.2f s (%lld updates), evaluation %.2f s",
                learner_->LearningSeconds(), static_cast<long long>(updates_), eval_seconds_);
  return line;
}

// ---- checkpoints ----
// Layout (format "apb-offline-checkpoint"; attributes run, identity, code_version):
//   loop/updates (1); loop/losses (updates); loop/curve_steps (m), loop/curve_returns (m x n)
//   eval/..., learner/...

void OfflineLoop::SaveCheckpoint(const std::string& path, const RunDescription& run) const {
  SaveRunCheckpoint(path, std::string(kFormat), kFormatVersion, run, [&](h5::File& f) {
    WriteUpdates(f, updates_, losses_);
    WriteCurve(f, "loop", curve_, config_.params.size());
    evaluator_->Save(f, "eval");
    learner_->Save(f, "learner");
  });
}

void OfflineLoop::LoadCheckpoint(const std::string& path, const RunDescription& run) {
  const h5::File f =
      OpenRunCheckpoint(path, kFormat, kFormatVersion, run, "not an offline run checkpoint");
  std::vector<double> losses;
  const int64_t updates = ReadUpdates(f, config_.updates, &losses);
  const hsize_t k = config_.params.size();
  std::vector<EvalPoint> curve = ReadCurve(f, "loop", k);
  learner_->Load(f, "learner");
  evaluator_->Load(f, "eval");
  updates_ = updates;
  losses_ = std::move(losses);
  curve_ = std::move(curve);
}

}  // namespace apb::rl
