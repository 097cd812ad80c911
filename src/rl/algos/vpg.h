// Vanilla policy gradient (Williams 1992, with a learned value baseline and GAE; Spinning Up's
// VPG) for num_learners learners in lockstep, as an on-policy learner (rl/on_policy_loop.h). The
// policy is the diagonal Gaussian MLP the gradient-based meta-RL baselines adapt (baselines.md
// §2: a mean network and a state-independent log-std per learner); MAML's inner step is this
// update with plain SGD. Per iteration: GAE from the value network, advantages normalised per
// learner, one policy step on -mean log π(a|s) A, then value_steps regression steps on the
// returns.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "nn/adam.h"
#include "nn/log_std_param.h"
#include "nn/mlp.h"
#include "rl/on_policy_loop.h"

namespace apb::rl {

struct VpgConfig {
  std::vector<int64_t> hidden = {64, 64};  // policy mean and value networks
  std::string activation = "tanh";         // of their hidden layers
  double discount = 0.99;
  double gae_lambda = 0.97;
  float policy_lr = 3e-3f;
  float value_lr = 1e-3f;
  int value_steps = 20;                    // regression steps per iteration
  double init_std = 1.0;
};

template <class V>
void VisitFields(VpgConfig& c, V& v) {
  v.Field("hidden", c.hidden, {.lo = 1, .hi = 4096, .min_size = 1, .max_size = 16});
  v.Field("activation", c.activation, {.choices = {"tanh", "relu"}});
  v.Field("discount", c.discount, {.lo = 0, .hi = 1});
  v.Field("gae_lambda", c.gae_lambda, {.lo = 0, .hi = 1});
  v.Field("policy_lr", c.policy_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("value_lr", c.value_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("value_steps", c.value_steps, {.lo = 0, .hi = 10000});
  v.Field("init_std", c.init_std, {.lo = 0, .hi = 100, .lo_open = true});
}

struct VpgRunConfig {
  OnPolicyConfig loop;
  VpgConfig vpg;
};

template <class V>
void VisitFields(VpgRunConfig& c, V& v) {
  VisitFields(c.loop, v);
  v.Section("vpg", c.vpg);
}

class VpgLearner : public OnPolicyLearner {
 public:
  // envs_per_learner: the rollout's environments of each learner (grouped by learner).
  VpgLearner(const VpgConfig& config, const LearnerDims& dims, int envs_per_learner);
  ~VpgLearner() override;

  void Sample(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions,
              std::span<float> log_prob) override;
  // Deterministic: the mean. Sampled: from π with one stream per row.
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;
  double Update(const RolloutStore& rollout) override;
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params) const override;
  double LearningSeconds() const override { return seconds_; }
  std::string LearningStages() const override;

  const nn::ParamSet& policy_params() const { return policy_params_; }
  const nn::LogStdParam& log_std() const { return *log_std_; }

 private:
  void Mean(nn::ConstMatrixView obs, int64_t rows_per_learner, nn::MlpCache& cache);
  void Gather(const RolloutStore& rollout);
  void Advantages(const RolloutStore& rollout);
  void PolicyStep(int64_t rows_per_learner);
  double ValueSteps(int64_t rows_per_learner);

  VpgConfig config_;
  LearnerDims dims_;
  int envs_per_learner_;
  nn::ParamSet policy_params_, value_params_;
  std::unique_ptr<nn::Mlp> mean_, value_;
  std::unique_ptr<nn::LogStdParam> log_std_;
  std::unique_ptr<nn::Adam> policy_adam_, value_adam_;
  double seconds_ = 0.0, value_seconds_ = 0.0;

  // workspace (rows: the rollout's, grouped by learner; grown when a rollout is larger)
  nn::MlpCache act_cache_, mean_cache_, value_cache_;
  nn::RowMatrix eps_;  // (num_envs x act_dim)
  std::vector<int64_t> order_;  // learner-grouped row -> rollout row
  nn::RowMatrix obs_, next_obs_, action_;         // (rows x dim), grouped by learner
  std::vector<float> values_, next_values_;        // (rows) in the rollout's order
  std::vector<float> adv_, ret_;                   // (rows) in the rollout's order
  nn::RowMatrix adv_grouped_, ret_grouped_, log_prob_, d_log_prob_, d_mean_, d_v_;  // (rows x .)
};

std::unique_ptr<OnPolicyLoop> MakeVpgLoop(const VpgRunConfig& config);

}  // namespace apb::rl
