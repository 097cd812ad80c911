// Soft actor-critic (Haarnoja et al. 2018, "SAC: Algorithms and Applications": twin Q, a
// learned temperature) for num_learners learners in lockstep, as an off-policy learner
// (rl/off_policy_learner.h). The actor is an MLP to [mean | log_std] with SAC's tanh-Gaussian
// head (nn/tanh_gaussian.h). With `value_network` it is the first SAC paper's variant that PEARL
// builds on: a state-value network V and its target, Q trained towards r + γ V'(s'), V towards
// min Q(s, ã) - α log π(ã|s). Every learner owns all its networks; their rows go through each
// network as one stacked batch, grouped by learner.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "nn/adam.h"
#include "nn/mlp.h"
#include "nn/tanh_gaussian.h"
#include "nn/twin_critic.h"
#include "rl/off_policy_learner.h"
#include "rl/off_policy_loop.h"

namespace apb::rl {

struct SacConfig {
  std::vector<int64_t> hidden = {256, 256};  // actor, critics and V
  int batch_size = 256;                      // rows per learner per update
  double discount = 0.99;
  float tau = 0.005f;                        // polyak rate of the targets
  float actor_lr = 3e-4f;
  float critic_lr = 3e-4f;                   // Q and V
  float alpha_lr = 3e-4f;
  bool learn_alpha = true;                   // false: α stays init_alpha (PEARL: 1)
  double init_alpha = 1.0;
  double target_entropy_per_dim = -1.0;      // target entropy = this × act_dim
  double reward_scale = 1.0;                 // rewards × this in the targets (PEARL: 5)
  bool value_network = false;                // SAC v1: V and V' instead of target critics
};

template <class V>
void VisitFields(SacConfig& c, V& v) {
  v.Field("hidden", c.hidden, {.lo = 1, .hi = 4096, .min_size = 1, .max_size = 16});
  v.Field("batch_size", c.batch_size, {.lo = 1, .hi = 1 << 16});
  v.Field("discount", c.discount, {.lo = 0, .hi = 1});
  v.Field("tau", c.tau, {.lo = 0, .hi = 1, .lo_open = true});
  v.Field("actor_lr", c.actor_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("critic_lr", c.critic_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("alpha_lr", c.alpha_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("learn_alpha", c.learn_alpha, {});
  v.Field("init_alpha", c.init_alpha, {.lo = 0, .hi = 1e6, .lo_open = true});
  v.Field("target_entropy_per_dim", c.target_entropy_per_dim, {.lo = -100, .hi = 100});
  v.Field("reward_scale", c.reward_scale, {.lo = 0, .hi = 1e6, .lo_open = true});
  v.Field("value_network", c.value_network, {});
}

// `apb sac`: the loop and the learner; the learner's keys sit in the preset's [sac] table.
struct SacRunConfig {
  OffPolicyConfig loop;
  SacConfig sac;
  void Validate() const {
    loop.Validate();
    ValidateFields(sac, "sac");
  }
};

template <class V>
void VisitFields(SacRunConfig& c, V& v) {
  VisitFields(c.loop, v);
  v.Section("sac", c.sac);
}

// What a learner built on this one (PEARL, rl/algos/pearl.h) sets beyond `apb sac`'s keys;
// the defaults are `apb sac`'s SAC.
struct SacOptions {
  std::vector<int64_t> actor_hidden;  // empty: SacConfig::hidden
  // weights on the means (over a learner's rows and the action dimensions) of the pre-squash
  // mean^2 and log_std^2 in the actor loss (PEARL: 1e-3 each)
  double policy_mean_reg = 0.0;
  double policy_log_std_reg = 0.0;
};

// Wall time spent in each stage of Update, summed over all updates so far.
struct SacTiming {
  double sample = 0, critic = 0, actor = 0, alpha = 0, polyak = 0;
  double Total() const { return sample + critic + actor + alpha + polyak; }
};

// The networks of num_learners SAC learners, each learner's part one task of every network.
struct SacNetworks {
  SacNetworks(const SacConfig& config, const LearnerDims& dims,
              const std::vector<int64_t>& actor_hidden);
  SacNetworks(const SacNetworks&) = delete;
  SacNetworks& operator=(const SacNetworks&) = delete;

  nn::ParamSet actor_params;
  nn::Mlp actor;  // obs -> hidden -> [mean | log_std]
  nn::TwinCritic critic, critic_target;
  nn::ParamSet value_params, value_target_params;
  std::unique_ptr<nn::Mlp> value, value_target;  // obs -> hidden -> 1 (value_network only)
  nn::ParamSet alpha_params;
  int log_alpha = -1;  // tensor (num_learners)
  std::unique_ptr<nn::Adam> actor_adam, critic_adam, value_adam, alpha_adam;
};

class SacLearner : public OffPolicyLearner {
 public:
  SacLearner(const SacConfig& config, const LearnerDims& dims, const SacOptions& options = {});
  ~SacLearner() override;

  // Training actions are samples of π (streams: the loop's exploration streams).
  void Explore(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) override;
  // Deterministic: tanh(mean). Sampled: from π with one stream per row.
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;
  double Update(const MultiTaskReplay& replay) override;
  // The same update from a batch the caller prepared (batch.num_tasks == num_learners,
  // batch.batch == batch_size).
  double UpdateFromBatch(const StackedBatch& batch);

  // ---- the update split into parts (PEARL, also over MPI ranks: rl/algos/pearl.h) ----
  // One learner (num_learners 1, value_network) whose batch_size rows are parts of part_rows
  // rows each, of which this process holds some: the first `rows` rows of batch (whole parts,
  // maybe none). Each network's weight gradient is computed per part, part p's at
  // parts[p * stride + its offset] in its ParamSet's slab layout, so that the caller can add
  // the parts of every process over one fixed tree (dist::Communicator::TreeSumAllRanges) and
  // get the same sums however the parts are split; Apply* then steps with the sums.
  // Critic part (CriticPartSize floats): the critic gradient. d_obs (rows x obs_dim) is
  // OVERWRITTEN with the critic loss's gradient w.r.t. the critics' observation input (PEARL
  // trains its encoder with the z columns).
  int64_t CriticPartSize() const;
  void CriticPartGrads(const StackedBatch& batch, int64_t rows, int64_t part_rows, float* parts,
                       int64_t stride, nn::MatrixView d_obs);
  // The sum of (Q1 - y)^2 + (Q2 - y)^2 over rows [r0, r0 + n) of the last CriticPartGrads (the
  // critic loss is the sum over all parts / batch_size).
  double SquaredErrors(int64_t r0, int64_t n) const;
  // The critics' Adam step with the summed critic part.
  void ApplyCriticParts(std::span<const float> summed);
  // Actor part (ActorPartSize floats): [actor gradient | V gradient | sum of log π + target
  // entropy (α's loss)]; streams: one per part held, the actor's samples of its rows.
  int64_t ActorPartSize() const;
  void ActorPartGrads(const StackedBatch& batch, int64_t rows, int64_t part_rows,
                      std::span<Rng> streams, float* parts, int64_t stride);
  // The actor's, V's (and α's) Adam steps with the summed actor part, then V's Polyak step.
  void ApplyActorParts(std::span<const float> summed);
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params) const override;
  double LearningSeconds() const override { return timing_.Total(); }
  std::string LearningStages() const override;

  const SacConfig& config() const { return config_; }
  const std::vector<int64_t>& actor_hidden() const { return actor_hidden_; }
  double alpha(int learner) const;
  int64_t num_updates() const { return num_updates_; }
  SacNetworks& networks() { return *nets_; }

 private:
  void ActorForward(nn::ConstMatrixView obs, int64_t rows_per_learner, std::span<Rng> streams,
                    bool sample, nn::MlpCache& mlp_cache, nn::TanhGaussianCache& head_cache);
  double CriticErrors(const StackedBatch& batch, int64_t rows, int64_t rows_per_task);
  double CriticStep(const StackedBatch& batch);
  void ActorAndValueErrors(const StackedBatch& batch, int64_t rows, int64_t rows_per_task,
                           std::span<Rng> streams);
  void ActorAndValueStep(const StackedBatch& batch);
  void AlphaStep(const StackedBatch& batch);
  void PolyakStep();
  void CheckParts(int64_t rows, int64_t part_rows) const;

  SacConfig config_;
  LearnerDims dims_;
  SacOptions options_;
  std::vector<int64_t> actor_hidden_;
  std::unique_ptr<SacNetworks> nets_;
  nn::TanhGaussian head_;
  std::vector<Rng> sample_rng_, target_rng_, actor_rng_;  // (num_learners) each
  int64_t num_updates_ = 0;
  SacTiming timing_;

  // workspace, sized once for num_learners * batch_size rows (acting: grown for evaluation)
  StackedBatch batch_;
  nn::MlpCache actor_cache_, next_actor_cache_, act_cache_, value_cache_;
  nn::TanhGaussianCache head_cache_, next_head_cache_, act_head_cache_;
  nn::TwinCriticCache critic_cache_, target_critic_cache_;
  nn::RowMatrix target_y_;        // (rows x 1) Q target
  std::vector<double> sq_error_;  // (rows) (Q1 - y)^2 + (Q2 - y)^2
  nn::RowMatrix value_target_;    // (rows x 1) V target (value_network)
  nn::RowMatrix d_q1_, d_q2_, d_v_;  // (rows x 1)
  nn::RowMatrix d_action_;        // (rows x act_dim) d(-min Q)/dã
  nn::RowMatrix d_log_prob_;      // (rows x 1)
  nn::RowMatrix d_out_;           // (rows x 2 act_dim) gradient at the actor's output
};

std::unique_ptr<OffPolicyLoop> MakeSacLoop(const SacRunConfig& config);

}  // namespace apb::rl
