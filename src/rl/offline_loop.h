// The offline training loop: a learner updates from data it holds (a demonstration or
// offline-RL dataset), never acting during training; the loop counts updates, evaluates every
// eval_every updates with the shared protocol (rl/evaluation.h, here with an evaluation horizon
// of its own), and checkpoints, as every loop. The algorithm is the OfflineLearner: behaviour
// cloning (rl/algos/bc.h), later Meta-DT.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "rl/evaluation.h"
#include "rl/training_run.h"
#include "sim/registry.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

struct OfflineConfig {
  std::string family = "cheetah-vel";  // of the evaluation tasks
  std::vector<double> params = {0.0};  // the evaluation task of every learner
  int64_t updates = 20000;
  int64_t eval_every = 2000;           // updates between evaluations
  int eval_episodes = 10;
  int eval_horizon = 0;                // 0: the family's horizon
  uint64_t seed = 0;
  int num_threads = 0;

  void Validate() const;
};

template <class V>
void VisitFields(OfflineConfig& c, V& v) {
  v.Field("family", c.family, {.choices = sim::FamilyNames()});
  v.Field("params", c.params, {.lo = -1e6, .hi = 1e6, .min_size = 1, .max_size = 4096});
  v.Field("updates", c.updates, {.lo = 1, .hi = 1e10, .identity = false});
  v.Field("eval_every", c.eval_every, {.lo = 1, .hi = 1e10});
  v.Field("eval_episodes", c.eval_episodes, {.lo = 1, .hi = 10000});
  v.Field("eval_horizon", c.eval_horizon, {.lo = 0, .hi = 1e6});
  v.Field("seed", c.seed, {.lo = 0, .hi = 9.0e15});
  v.Field("threads", c.num_threads, {.lo = 0, .hi = 4096, .identity = false});
}

class OfflineLearner : public EvalPolicy {
 public:
  // One update of every learner from its data; returns the main loss (mean over learners).
  virtual double Update() = 0;
  virtual void Save(h5::File& f, const std::string& group) const = 0;
  virtual void Load(const h5::File& f, const std::string& group) = 0;
  virtual void SavePolicy(const std::string& path, const std::string& family,
                          const std::vector<double>& params) const = 0;
  virtual double LearningSeconds() const = 0;
};

class OfflineLoop : public TrainingRun {
 public:
  OfflineLoop(const OfflineConfig& config, std::unique_ptr<OfflineLearner> learner);
  ~OfflineLoop() override;

  // step() counts updates.
  void Run(const std::function<void(const RunProgress&)>& on_progress,
           const std::function<void(const EvalPoint&)>& on_eval = {},
           double progress_seconds = 1.0) override;
  EvalPoint Evaluate();

  int64_t step() const override { return updates_; }
  int64_t total_steps() const override { return config_.updates; }
  const std::vector<EvalPoint>& curve() const override { return curve_; }
  const std::string& family() const override { return config_.family; }
  const std::vector<double>& params() const override { return config_.params; }
  void SaveCheckpoint(const std::string& path, const RunDescription& run) const override;
  void LoadCheckpoint(const std::string& path, const RunDescription& run) override;
  void SavePolicy(const std::string& path) const override;
  std::string TimingSummary() const override;

  const OfflineConfig& config() const { return config_; }
  template <class L>
  L& learner_as() {
    auto* l = dynamic_cast<L*>(learner_.get());
    APB_CHECK(l != nullptr);
    return *l;
  }
  // The loss of every update so far, mean over learners: (updates).
  const std::vector<double>& losses() const { return losses_; }
  // Returns of every episode of the last evaluation (num_learners x eval_episodes).
  const std::vector<double>& last_episode_returns() const;

 private:
  OfflineConfig config_;
  std::unique_ptr<OfflineLearner> learner_;
  std::unique_ptr<Evaluator> evaluator_;
  int64_t updates_ = 0;
  std::vector<double> losses_;
  double eval_seconds_ = 0.0;
  std::vector<EvalPoint> curve_;
};

}  // namespace apb::rl
