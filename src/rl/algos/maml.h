// MAML-TRPO (Finn et al. 2017), ANIL (Raghu et al. 2020) and CAVIA (Zintgraf et al. 2019) as
// one on-policy learner (baselines.md §2-4, §8): they differ only in what the inner loop adapts
// (rl/algos/maml_inner.h): all policy parameters, the head (optionally with the log-std), or a
// context vector φ fed to the policy and reset to 0 for every task.
//
// One meta-iteration on the on-policy loop, whose learners are the meta-batch's tasks
// (envs_per_learner trajectories each, fresh tasks every iteration with resample_tasks):
//   1. the loop's rollout with θ; per task the linear baseline (rl/linear_baseline.h), GAE
//      (γ, λ = 1) and advantages normalised per task; the inner VPG step θ'_k;
//   2. a second rollout with θ'_k for task k (RolloutSource::CollectAgain), processed the same;
//   3. TRPO on θ (rl/trpo.h) for the post-adaptation surrogate, the gradient and the Fisher
//      product taken through the inner step (second order unless first_order).
// Test time (MamlLearner::Mode::kAdapt): every Update takes one more inner step on the task's
// fresh rollout and records the rollout's mean return (the OOD protocol, baselines.md §2.3).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <tbb/enumerable_thread_specific.h>

#include "common/config_fields.h"
#include "rl/algos/maml_inner.h"
#include "rl/algos/maml_policy.h"
#include "rl/linear_baseline.h"
#include "rl/on_policy_loop.h"
#include "rl/trpo.h"

namespace apb::rl {

struct MamlConfig {
  std::string variant = "maml";            // maml | anil | cavia
  std::vector<int64_t> hidden = {64, 64};  // the policy's mean network
  std::string activation = "tanh";
  double init_std = 1.0;
  double action_scale = 1.0;  // env action = policy action / scale (pytorch-maml-rl: 10)
  int context_dim = 50;       // CAVIA's φ
  bool anil_log_std = true;   // ANIL's head includes the log-std (exploring_meta does)
  float inner_lr = 0.1f;
  bool first_order = false;
  double discount = 0.99;
  double gae_lambda = 1.0;
  double baseline_reg = 1e-5;
  TrpoConfig trpo;
};

template <class V>
void VisitFields(MamlConfig& c, V& v) {
  v.Field("variant", c.variant, {.choices = {"maml", "anil", "cavia"}});
  v.Field("hidden", c.hidden, {.lo = 1, .hi = 4096, .min_size = 1, .max_size = 16});
  v.Field("activation", c.activation, {.choices = {"tanh", "relu"}});
  v.Field("init_std", c.init_std, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("action_scale", c.action_scale, {.lo = 0, .hi = 1e6, .lo_open = true});
  v.Field("context_dim", c.context_dim, {.lo = 1, .hi = 4096});
  v.Field("anil_log_std", c.anil_log_std, {});
  v.Field("inner_lr", c.inner_lr, {.lo = 0, .hi = 1e4});
  v.Field("first_order", c.first_order, {});
  v.Field("discount", c.discount, {.lo = 0, .hi = 1});
  v.Field("gae_lambda", c.gae_lambda, {.lo = 0, .hi = 1});
  v.Field("baseline_reg", c.baseline_reg, {.lo = 0, .hi = 1e6});
  v.Section("trpo", c.trpo);
}

// The OOD test (baselines.md §2.3): `steps` test-time gradient steps on each task of
// `params`, each on a fresh batch of `trajectories` trajectories. A task listed twice is
// tested twice, on other random draws (apb maml's seeds per repeat).
struct MamlTestConfig {
  std::string family;          // empty: the training family (cheetah-vel -> cheetah-dir: another)
  std::vector<double> params;  // empty: the test family's OOD task(s)
  int steps = 50;
  int trajectories = 20;
  float lr = 0.1f;
};

template <class V>
void VisitFields(MamlTestConfig& c, V& v) {
  v.Field("family", c.family, {});
  v.Field("params", c.params, {.lo = -1e6, .hi = 1e6, .max_size = 64});
  v.Field("steps", c.steps, {.lo = 0, .hi = 100000});
  v.Field("trajectories", c.trajectories, {.lo = 1, .hi = 65536});
  v.Field("lr", c.lr, {.lo = 0, .hi = 1e4});
}

struct MamlRunConfig {
  OnPolicyConfig loop;
  int meta_batch = 0;  // > 0: tasks per meta-batch, replacing loop.params by training draws
  MamlConfig learner;
  MamlTestConfig test;
};

template <class V>
void VisitFields(MamlRunConfig& c, V& v) {
  VisitFields(c.loop, v);
  v.Field("meta_batch", c.meta_batch, {.lo = 0, .hi = 4096});
  v.Section("learner", c.learner);
  v.Section("test", c.test);
}

// One meta-iteration's (or test step's) record.
struct MamlIterationStats {
  double pre_return = 0.0;   // mean episode return of the rollout with θ (test: the batch)
  double post_return = 0.0;  // ... with θ'_k (meta-training only)
  double kl = 0.0;           // of the accepted TRPO step (0 if none)
  int line_search_tries = 0;
};

class MamlLearner : public OnPolicyLearner {
 public:
  enum class Mode { kMetaTrain, kAdapt };
  MamlLearner(const MamlConfig& config, const LearnerDims& dims, int envs_per_learner,
              Mode mode = Mode::kMetaTrain);
  ~MamlLearner() override;

  void Sample(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions,
              std::span<float> log_prob) override;
  // With θ (meta-training) or the adapted parameters (test time).
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;
  double Update(const RolloutStore& rollout) override;  // test time
  double UpdateWithRollouts(const RolloutStore& rollout, RolloutSource& more) override;
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params) const override;
  double LearningSeconds() const override;
  std::string LearningStages() const override;

  const MamlPolicy& policy() const { return *policy_; }
  std::span<const float> theta() const { return policy_->params().values(); }
  // Test time: start every task from these meta-parameters (φ reset to 0).
  void SetTheta(std::span<const float> theta);
  std::span<const float> adapted(int task) const;  // θ'_k of the last iteration / test step
  const std::vector<float>& inner_mask() const { return inner_mask_; }
  const std::vector<MamlIterationStats>& history() const { return history_; }
  // What SavePolicy records as the meta-training that made θ (MetaTrainingToml below).
  void set_meta_training_record(std::string toml) { meta_training_record_ = std::move(toml); }

 private:
  struct TaskRows;  // one rollout regrouped by task, with advantages
  struct Scratch;
  void Process(const RolloutStore& rollout, TaskRows& d, double* mean_return);
  PgBatch Batch(const TaskRows& d, int task) const;
  void InnerSteps(std::span<const float> x0, bool per_task_x0);
  void OldPolicy();
  TrpoResult OuterStep();
  void PreparePoints();
  void MetaGradient(std::span<float> g);
  void FisherProduct(std::span<const float> v, std::span<float> out);
  LossAndKl Evaluate(std::span<const float> theta);
  void Forward(int task, std::span<const float> x, nn::ConstMatrixView obs, int64_t r0,
               int64_t n);
  void ReduceTasks(std::span<float> out);

  MamlConfig config_;
  LearnerDims dims_;
  int envs_per_learner_;
  Mode mode_;
  std::unique_ptr<MamlPolicy> policy_;
  std::vector<float> inner_mask_, outer_mask_;
  InnerStep step_;
  int phase_ = 0;                 // 0: Sample with θ; 1: with the adapted parameters
  std::vector<float> adapted_;    // (K x P) θ'_k
  std::vector<float> task_out_;   // (K x P) per-task products, reduced in task order
  // Per task, what the outer step's products share while CG iterates: the PG point at θ on
  // the train rows (second order only) and the point at θ'_k on the valid rows.
  std::vector<MamlPolicyPoint> train_points_, valid_points_;
  std::unique_ptr<TaskRows> train_, valid_;
  std::vector<float> old_log_prob_;  // (valid rows) log π_θ'_k at the old θ
  nn::RowMatrix old_mean_;           // (valid rows x act_dim)
  nn::RowMatrix old_log_std_;        // (K x act_dim)
  std::unique_ptr<tbb::enumerable_thread_specific<Scratch>> scratch_;
  nn::RowMatrix mean_, log_std_, eps_;  // acting: (rows x act_dim), (K x act_dim)
  std::vector<MamlIterationStats> history_;
  std::string meta_training_record_;
  double baseline_s_ = 0, inner_s_ = 0, trpo_s_ = 0, act_s_ = 0;
};

std::unique_ptr<OnPolicyLoop> MakeMamlLoop(const MamlRunConfig& config);

// The fields that decide a run's meta-trained θ (all but the test and the thread count) as
// TOML. The policy file records them (attribute maml_meta_training) so that a test-only run
// (apb maml --policy) can check that it tests what its config says.
std::string MetaTrainingToml(MamlRunConfig config);
// That record of an apb maml policy file, or "" if it has none (files of earlier versions).
std::string RecordedMetaTraining(const std::string& path);
// θ from an apb maml policy file for a run of `config`: the file's kind and sizes must be
// those of config's policy (throws apb::Error naming the file).
std::vector<float> LoadMamlTheta(const std::string& path, const MamlRunConfig& config);

}  // namespace apb::rl
