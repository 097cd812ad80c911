// A training loop for offline learners that are not evaluated in an environment while they
// train (Meta-DT's world model and its decision transformer, stages 1 and 2): the loop counts
// updates, and every eval_every updates appends to the curve the mean training loss of the
// updates since the previous point (the curve's quantity is "loss", not a return). Checkpoints
// and --resume as every loop (rl/training_run.h): the update count, every loss, the curve and
// the learner's state.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rl/training_run.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

class LossLearner {
 public:
  virtual ~LossLearner() = default;
  // One update; returns its loss (before the step).
  virtual double Update() = 0;
  virtual void Save(h5::File& f, const std::string& group) const = 0;
  virtual void Load(const h5::File& f, const std::string& group) = 0;
  // The learned model as a file (written at every curve point).
  virtual void SaveModel(const std::string& path) const = 0;
  virtual double LearningSeconds() const = 0;
};

struct LossCurveConfig {
  std::string family;                  // of the data, for the curve files
  std::vector<double> params;          // the data's tasks, for the curve files
  int64_t updates = 1000;
  int64_t eval_every = 100;            // updates per curve point
  int num_threads = 0;
  void Validate() const;               // apb::Error naming the field
};

class LossCurveLoop : public TrainingRun {
 public:
  LossCurveLoop(const LossCurveConfig& config, std::unique_ptr<LossLearner> learner);
  ~LossCurveLoop() override;

  void Run(const std::function<void(const RunProgress&)>& on_progress,
           const std::function<void(const EvalPoint&)>& on_eval,
           double progress_seconds) override;

  int64_t step() const override { return updates_; }
  int64_t total_steps() const override { return config_.updates; }
  const std::vector<EvalPoint>& curve() const override { return curve_; }
  const std::string& family() const override { return config_.family; }
  // One curve column: the mean loss over all tasks' data.
  const std::vector<double>& params() const override { return column_; }
  std::string curve_quantity() const override { return "loss"; }
  void SaveCheckpoint(const std::string& path, const RunDescription& run) const override;
  void LoadCheckpoint(const std::string& path, const RunDescription& run) override;
  void SavePolicy(const std::string& path) const override { learner_->SaveModel(path); }
  std::string TimingSummary() const override;

  const std::vector<double>& losses() const { return losses_; }
  LossLearner& learner() { return *learner_; }

 private:
  LossCurveConfig config_;
  std::vector<double> column_;  // {0}: the curve has one column
  std::unique_ptr<LossLearner> learner_;
  int64_t updates_ = 0;
  std::vector<double> losses_;
  std::vector<EvalPoint> curve_;
};

}  // namespace apb::rl
