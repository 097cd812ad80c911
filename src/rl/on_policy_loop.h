// The on-policy training loop: num_learners learners, each acting in envs_per_learner
// environments of one BatchSim (environment e belongs to learner e / envs_per_learner). An
// iteration collects rollout_steps lockstep steps with the learners' sampled actions into a
// RolloutStore, then the learner updates from it; optionally every iteration draws fresh tasks
// from the family's training distribution (meta-RL) and restarts the episodes. Evaluation
// every eval_every environment steps with the shared protocol (rl/evaluation.h), checkpoints
// and progress as every loop. The algorithm is the OnPolicyLearner: VPG (rl/algos/vpg.h), later
// MAML/ANIL/CAVIA and PPO.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "rl/evaluation.h"
#include "rl/off_policy_learner.h"
#include "rl/rollout_store.h"
#include "rl/training_run.h"
#include "sim/batch_sim.h"
#include "sim/registry.h"

namespace apb::rl {

struct OnPolicyConfig {
  std::string family = "point-reach";
  std::vector<double> params = {0.0};  // one task per learner (its first tasks when resampled)
  int envs_per_learner = 8;
  int64_t steps = 100000;              // environment steps per environment
  int64_t rollout_steps = 200;         // lockstep steps per iteration
  bool reset_each_iteration = true;    // rollouts start new episodes (whole-episode methods)
  bool resample_tasks = false;         // fresh training tasks every iteration
  int64_t eval_every = 2000;           // environment steps per environment
  int eval_episodes = 5;
  // The test on other tasks (the OOD task) at every evaluation, for learners with one policy
  // for every task (VariBAD): test_episodes consecutive episodes on each test task (0:
  // eval_episodes), beside the evaluation on the training tasks. Empty test_params: no test.
  std::string test_family;          // "": `family`
  std::vector<double> test_params;
  int test_episodes = 0;
  bool never_terminate = false;
  uint64_t seed = 0;
  int num_threads = 0;

  // The family of the test tasks: test_family, or the training family when it is empty.
  const std::string& TestFamily() const { return test_family.empty() ? family : test_family; }
  void Validate() const;
};

template <class V>
void VisitFields(OnPolicyConfig& c, V& v) {
  v.Field("family", c.family, {.choices = sim::FamilyNames()});
  v.Field("params", c.params, {.lo = -1e6, .hi = 1e6, .min_size = 1, .max_size = 4096});
  v.Field("envs_per_learner", c.envs_per_learner, {.lo = 1, .hi = 65536});
  v.Field("steps", c.steps, {.lo = 1, .hi = 1e10, .identity = false});
  v.Field("rollout_steps", c.rollout_steps, {.lo = 1, .hi = 1e6});
  v.Field("reset_each_iteration", c.reset_each_iteration, {});
  v.Field("resample_tasks", c.resample_tasks, {});
  v.Field("eval_every", c.eval_every, {.lo = 1, .hi = 1e10});
  v.Field("eval_episodes", c.eval_episodes, {.lo = 1, .hi = 10000});
  v.Field("test_family", c.test_family, {});
  v.Field("test_params", c.test_params, {.lo = -1e6, .hi = 1e6, .max_size = 4096});
  v.Field("test_episodes", c.test_episodes, {.lo = 0, .hi = 10000});
  v.Field("never_terminate", c.never_terminate, {});
  v.Field("seed", c.seed, {.lo = 0, .hi = 9.0e15});
  v.Field("threads", c.num_threads, {.lo = 0, .hi = 4096, .identity = false});
}

// A second (third, ...) rollout inside one iteration, for learners with several phases (MAML:
// before and after the inner step). CollectAgain restarts every environment's episode on the
// same tasks and collects rollout_steps lockstep steps with the learner's current Sample; the
// store it returns is the loop's, valid until the next collection.
class RolloutSource {
 public:
  virtual ~RolloutSource() = default;
  virtual const RolloutStore& CollectAgain() = 0;
};

class OnPolicyLearner : public EvalPolicy {
 public:
  // Rollout actions, sampled: obs (num_envs x obs_dim), rows grouped by learner; actions
  // (num_envs x act_dim) and their log-probabilities (num_envs); rngs: one per environment.
  virtual void Sample(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions,
                      std::span<float> log_prob) = 0;
  // One iteration's update from the rollout of the current policy; returns the main loss.
  virtual double Update(const RolloutStore& rollout) = 0;
  // The iteration's update when the learner may collect more rollouts from `more`; the loop
  // calls this one. By default a single-rollout Update.
  virtual double UpdateWithRollouts(const RolloutStore& rollout, RolloutSource& more) {
    (void)more;
    return Update(rollout);
  }
  virtual void Save(h5::File& f, const std::string& group) const = 0;
  virtual void Load(const h5::File& f, const std::string& group) = 0;
  virtual void SavePolicy(const std::string& path, const std::string& family,
                          const std::vector<double>& params) const = 0;
  virtual double LearningSeconds() const = 0;
  virtual std::string LearningStages() const = 0;
  // Whether evaluation carries the task context across consecutive episodes (VariBAD); the
  // loop resets the context whenever it restarts the episodes and shows it every step.
  virtual bool carry_context() const { return false; }
  // Whether every learner acts with the same networks, so that the learner can be tested on
  // tasks it was not trained on (OnPolicyConfig::test_params).
  virtual bool one_policy_for_all_tasks() const { return false; }
};

// The sizes an on-policy learner is built for (num_learners, obs and action widths, seed);
// its rollouts have num_learners * envs_per_learner environments.
LearnerDims LearnerDimsFor(const OnPolicyConfig& config);

class OnPolicyLoop : public TrainingRun, private RolloutSource {
 public:
  OnPolicyLoop(const OnPolicyConfig& config, std::unique_ptr<OnPolicyLearner> learner);
  ~OnPolicyLoop() override;

  void Run(const std::function<void(const RunProgress&)>& on_progress,
           const std::function<void(const EvalPoint&)>& on_eval = {},
           double progress_seconds = 1.0) override;
  // The evaluation on the training tasks (returned) and the test, if any (its returns are
  // appended to test_returns()).
  EvalPoint Evaluate();

  int64_t step() const override { return step_; }
  int64_t total_steps() const override { return config_.steps; }
  const std::vector<EvalPoint>& curve() const override { return curve_; }
  const std::string& family() const override { return config_.family; }
  const std::vector<double>& params() const override { return config_.params; }
  void SaveCheckpoint(const std::string& path, const RunDescription& run) const override;
  void LoadCheckpoint(const std::string& path, const RunDescription& run) override;
  void SavePolicy(const std::string& path) const override;
  // DIR/adaptation.csv (rl/test_episodes_file.h) when the run has a test; DIR/eval_episodes.csv
  // (the same layout, on the training tasks) when the learner carries its context.
  void WriteFinalFiles(const std::string& dir) const override;
  std::string TimingSummary() const override;

  const OnPolicyConfig& config() const { return config_; }
  // Per evaluation, the test's episode returns (test tasks x test episodes); empty: no test.
  const std::vector<std::vector<double>>& test_returns() const { return test_returns_; }
  // Per evaluation, the training tasks' episode returns (learners x eval episodes), kept when
  // the learner carries its context across them (the curve is their mean); else empty.
  const std::vector<std::vector<double>>& eval_returns() const { return eval_returns_; }
  template <class L>
  L& learner_as() {
    auto* l = dynamic_cast<L*>(learner_.get());
    APB_CHECK(l != nullptr);
    return *l;
  }
  int64_t iterations() const { return iterations_; }
  // The task of every learner in the current iteration.
  const std::vector<double>& current_params() const { return task_params_; }

 private:
  void Iterate();
  void CollectRollout();
  void ResampleTasks();
  const RolloutStore& CollectAgain() override;
  void MakeTestEvaluator(const sim::SimOptions& options);
  size_t EvalRowWidth() const {
    return config_.params.size() * static_cast<size_t>(config_.eval_episodes);
  }
  size_t TestRowWidth() const {
    return config_.test_params.size() * static_cast<size_t>(test_evaluator_->protocol().episodes);
  }

  OnPolicyConfig config_;
  std::unique_ptr<OnPolicyLearner> learner_;
  std::unique_ptr<sim::BatchSim> sim_;
  std::unique_ptr<Evaluator> evaluator_;
  std::unique_ptr<Evaluator> test_evaluator_;  // null: no test
  std::vector<std::vector<double>> test_returns_, eval_returns_;
  std::unique_ptr<RolloutStore> rollout_;
  std::vector<Rng> action_rng_;  // (num_envs) rollout sampling
  Rng task_rng_;                 // task resampling
  std::vector<double> task_params_;  // (num_learners)
  int64_t step_ = 0, iterations_ = 0;
  double last_loss_ = 0.0;
  double sim_seconds_ = 0.0, eval_seconds_ = 0.0;
  std::vector<EvalPoint> curve_;
  nn::RowMatrix obs_, next_obs_, actions_;  // (num_envs x dim)
  std::vector<float> log_prob_;             // (num_envs)
};

}  // namespace apb::rl
