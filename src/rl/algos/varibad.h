// VariBAD (Zintgraf et al. 2020; baselines.md §6) as an on-policy learner (rl/on_policy_loop.h):
// one policy and one belief encoder shared by every environment of the rollout, each
// environment on its own task (the loop's learners are task slots here; their networks are not
// per learner). A rollout of rollout_steps lockstep steps is one BAMDP meta-episode: the loop
// resets the episodes and the belief at its start, the belief is carried across the episode
// boundaries inside it, and the advantages run across them too (only the rollout's end is a
// BAMDP boundary). The policy reads [obs, μ, log σ²], normalised by running statistics; PPO
// updates it with the rewards scaled by a running return deviation; the RL loss does not reach
// the encoder. Then the rollout's trajectories enter the VAE buffer and the VAE takes its steps.
// Evaluation carries the belief across consecutive episodes (EvalProtocol::carry_context).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "nn/adam.h"
#include "nn/log_std_param.h"
#include "nn/mlp.h"
#include "rl/algos/ppo.h"
#include "rl/algos/varibad_norm.h"
#include "rl/algos/varibad_vae.h"
#include "rl/on_policy_loop.h"

namespace apb::rl {

struct VaribadConfig {
  std::vector<int64_t> policy_hidden = {256, 256};  // tanh; 2 x 256 by the same-size rule
  double init_std = 1.0;
  PpoConfig ppo;
  VaribadVaeConfig vae;
  int64_t buffer_trajectories = 10000;
  int vae_updates = 1;  // per iteration
  bool norm_obs = true, norm_belief = true, norm_reward = true;
};

template <class V>
void VisitFields(VaribadConfig& c, V& v) {
  v.Field("policy_hidden", c.policy_hidden, {.lo = 1, .hi = 4096, .min_size = 1, .max_size = 16});
  v.Field("init_std", c.init_std, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("buffer_trajectories", c.buffer_trajectories, {.lo = 1, .hi = 1e7});
  v.Field("vae_updates", c.vae_updates, {.lo = 0, .hi = 10000});
  v.Field("norm_obs", c.norm_obs, {});
  v.Field("norm_belief", c.norm_belief, {});
  v.Field("norm_reward", c.norm_reward, {});
  v.Section("ppo", c.ppo);  // sections after every plain key (a TOML table's order)
  v.Section("vae", c.vae);
}

struct VaribadRunConfig {
  OnPolicyConfig loop;
  VaribadConfig varibad;
};

// One flat table: the loop's keys and VariBAD's side by side (no name is shared).
template <class V>
void VisitFields(VaribadRunConfig& c, V& v) {
  VisitFields(c.loop, v);
  VisitFields(c.varibad, v);
}

class VaribadLearner : public OnPolicyLearner {
 public:
  // rollout_steps: the loop's, the length of every trajectory of the VAE buffer.
  VaribadLearner(const VaribadConfig& config, const LearnerDims& dims, int envs_per_learner,
                 int64_t rollout_steps);
  ~VaribadLearner() override;

  void Sample(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions,
              std::span<float> log_prob) override;
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;
  void ResetContext(int num_envs) override;
  void ObserveContext(const StepRows& step) override;
  bool carry_context() const override { return true; }
  bool one_policy_for_all_tasks() const override { return true; }
  double Update(const RolloutStore& rollout) override;
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params) const override;
  double LearningSeconds() const override { return ppo_seconds_ + vae_seconds_; }
  std::string LearningStages() const override;

  const VaribadVae& vae() const { return *vae_; }
  const VaeLoss& last_vae_loss() const { return last_vae_; }
  // (num_envs x 2 latent) the current beliefs, [μ | log σ²].
  const nn::RowMatrix& belief() const { return belief_; }

 private:
  void PolicyInput(nn::ConstMatrixView obs, const float* belief, int64_t rows, nn::RowMatrix& x) const;
  void Mean(nn::ConstMatrixView x);
  void Advantages(const RolloutStore& rollout);
  double PpoEpochs(const RolloutStore& rollout);
  double Minibatch(const RolloutStore& rollout, std::span<const int64_t> rows);

  VaribadConfig config_;
  LearnerDims dims_;
  int num_envs_;
  int64_t rollout_steps_, in_dim_;
  nn::ParamSet policy_params_;
  std::unique_ptr<nn::Mlp> mean_, value_;
  std::unique_ptr<nn::LogStdParam> log_std_;
  std::unique_ptr<nn::Adam> adam_;
  std::unique_ptr<VaribadVae> vae_;
  VaribadBuffer buffer_;
  RunningNorm obs_norm_, belief_norm_, return_norm_;
  Rng ppo_rng_, vae_rng_;
  VaeLoss last_vae_;
  double ppo_seconds_ = 0.0, vae_seconds_ = 0.0;

  // the context: one GRU state and belief per environment of the last ResetContext
  nn::RowMatrix hidden_, belief_;  // (envs x H), (envs x 2 latent)
  VaribadEncoderCache step_cache_;
  std::vector<float> rollout_belief_;  // (t*n x 2 latent) the beliefs Sample acted on
  std::vector<float> next_belief_;     // (T*n x 2 latent) the beliefs after each step
  // workspace
  nn::MlpCache act_cache_, mean_cache_, value_cache_;
  nn::RowMatrix x_, eps_;
  nn::RowMatrix x_all_, x_next_;                        // (T*n x in) policy inputs
  std::vector<float> values_, next_values_, reward_, adv_, ret_;  // (T*n)
  std::vector<uint8_t> bamdp_end_;                      // (T*n) truncation at the rollout's end
  std::vector<int64_t> perm_;
  nn::RowMatrix x_mb_, a_mb_, lp_mb_, d_lp_mb_, d_mean_mb_, d_v_mb_, ent_mb_, d_ent_mb_;
  std::vector<float> old_lp_mb_, adv_mb_, ret_mb_, old_v_mb_, v_mb_, d_lp_, d_v_;
};

std::unique_ptr<OnPolicyLoop> MakeVaribadLoop(const VaribadRunConfig& config);

}  // namespace apb::rl
