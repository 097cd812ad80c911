// PEARL (Rakelly et al. 2019; katerakelly/oyster): off-policy meta-RL with a probabilistic
// context encoder, on the shared SAC learner (rl/algos/sac.h, its V-network variant, fixed
// temperature 1, reward scale 5). One set of networks serves every task: the encoder
// (nn/context_encoder.h) infers q(z | c) from a task's recent transitions, z is appended to the
// observation of the policy, the twin Q and V, and the meta-batch's tasks go through them as one
// stacked batch (meta_batch x batch rows, one GEMM per layer). Only the critic loss trains the
// encoder (its gradient w.r.t. the z inputs, plus kl_lambda times the KL to the prior); V and
// the policy see z as data. The data collection and the schedule are the loop's
// (rl/algos/pearl_loop.h); this file is the maths and the task latents of acting.
// Over MPI ranks (docs/distributed.md, "PEARL") each rank holds a contiguous block of the
// training tasks' buffers and computes the meta-batch slots of its tasks; every weight gradient
// is a sum of per-slot gradients over one fixed tree of the meta_batch slots, so a run gives
// the same bits on any number of ranks.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "dist/communicator.h"
#include "nn/adam.h"
#include "nn/context_encoder.h"
#include "rl/algos/sac.h"
#include "rl/evaluation.h"
#include "rl/replay_buffer.h"

namespace apb::rl {

struct PearlConfig {
  int latent = 5;
  std::vector<int64_t> encoder_hidden = {200, 200, 200};
  std::vector<int64_t> policy_hidden = {256, 256};  // APB's size; oyster (`repo-default`): 3 x 300
  float encoder_lr = 3e-4f;
  double kl_lambda = 0.1;
  int meta_batch = 16;        // tasks per gradient step
  int embedding_batch = 100;  // context transitions per task per step
  bool next_obs_in_context = false;  // rand-params families: true
  double policy_mean_reg = 1e-3;
  double policy_log_std_reg = 1e-3;
  int exp_episodes = 2;  // evaluation episodes acted with prior z before the posterior is used
};

template <class V>
void VisitFields(PearlConfig& c, V& v) {
  v.Field("latent", c.latent, {.lo = 1, .hi = 256});
  v.Field("encoder_hidden", c.encoder_hidden, {.lo = 1, .hi = 4096, .min_size = 1, .max_size = 16});
  v.Field("policy_hidden", c.policy_hidden, {.lo = 1, .hi = 4096, .min_size = 1, .max_size = 16});
  v.Field("encoder_lr", c.encoder_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("kl_lambda", c.kl_lambda, {.lo = 0, .hi = 1e6});
  v.Field("meta_batch", c.meta_batch, {.lo = 1, .hi = 4096});
  v.Field("embedding_batch", c.embedding_batch, {.lo = 1, .hi = 1 << 16});
  v.Field("next_obs_in_context", c.next_obs_in_context, {});
  v.Field("policy_mean_reg", c.policy_mean_reg, {.lo = 0, .hi = 1e6});
  v.Field("policy_log_std_reg", c.policy_log_std_reg, {.lo = 0, .hi = 1e6});
  v.Field("exp_episodes", c.exp_episodes, {.lo = 0, .hi = 10000});
}

// oyster's SAC: 3 x 300 Q and V, V network, temperature fixed at 1, reward scale 5.
SacConfig PearlSacDefaults();

struct PearlDims {
  int obs_dim = 0, act_dim = 0;
  int num_train_tasks = 0;
  uint64_t seed = 0;
  // The run's processes; this one holds the training tasks comm->BlockOf(num_train_tasks).
  // null: one process.
  dist::Communicator* comm = nullptr;
};

class PearlLearner : public EvalPolicy {
 public:
  // sac.batch_size is the RL batch per task.
  PearlLearner(const PearlConfig& config, const SacConfig& sac, const PearlDims& dims);
  ~PearlLearner() override;

  // One gradient step: meta_batch training tasks drawn with replacement (the same draw on
  // every rank), sorted by task, each slot with a context of embedding_batch transitions from
  // its task's encoder buffer and sac.batch_size transitions from its RL buffer (both uniform
  // with replacement, from the slot's own streams). The buffers are this rank's tasks' (task
  // block().lo + i at i). Returns the critic loss.
  double Update(const MultiTaskReplay& rl_buffers, const MultiTaskReplay& encoder_buffers);

  // ---- acting in the loop's collection environments (num_envs rows) ----
  // z of env e ~ N(0, I), from `rng` (the env's task's stream).
  void SetPriorZ(int env, int num_envs, Rng& rng);
  // z of env e ~ q(z | c), c = embedding_batch transitions of `encoder_buffer` (oyster's
  // posterior collection re-infers from the task's encoder buffer after every trajectory).
  void SetPosteriorZ(int env, int num_envs, const ReplayBuffer& encoder_buffer, Rng& rng);
  // Sampled actions with each env's z; obs (num_envs x obs_dim), one stream per row.
  void Explore(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions);

  // ---- evaluation (EvalPolicy, carry_context protocol: one environment per test task) ----
  // Every env starts from the prior; after its exp_episodes-th episode and every later one its
  // z is drawn from the posterior of all its transitions so far (oyster's collect_paths).
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;
  void ResetContext(int num_envs) override;
  void ObserveContext(const StepRows& step) override;

  // The width of one context transition: s, a, r (and s').
  int context_dim() const;
  // d_z (tasks x latent) = the sum over each task's rows of the z columns of d_obs
  // (rows x obs_dim + latent, rows grouped by task, rows_per_task each).
  static void SumZGradients(nn::ConstMatrixView d_obs, int64_t rows_per_task, int obs_dim,
                            nn::MatrixView d_z);

  void Save(h5::File& f, const std::string& group) const;
  void Load(const h5::File& f, const std::string& group);
  // The policy file: the actor (entry "actor"), the encoder (entry "encoder"), what it was
  // trained on, the meta-training's settings (attribute pearl_meta_training) and its env steps.
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params, const std::string& meta_training,
                  int64_t env_steps) const;
  // Loads the actor and the encoder of such a file (sizes checked, errors name the file);
  // returns its env steps.
  int64_t LoadActing(const std::string& path);
  // The meta-training settings such a file records (throws naming the file if it has none).
  static std::string RecordedMetaTraining(const std::string& path);
  // The encoder's weights as an nn checkpoint (entry "encoder").
  void SaveEncoder(const std::string& path) const;

  SacLearner& sac() { return *sac_; }
  const SacLearner& sac() const { return *sac_; }
  nn::ContextEncoder& encoder() { return *encoder_; }
  nn::ParamSet& encoder_params() { return encoder_params_; }
  const PearlConfig& config() const { return config_; }
  double last_kl() const { return last_kl_; }
  // This rank's training tasks.
  dist::Block block() const { return block_; }
  double LearningSeconds() const {
    return sac_->LearningSeconds() + encoder_seconds_ + reduce_seconds_;
  }
  std::string LearningStages() const;

 private:
  // Draws the meta-batch and fills this rank's slots; returns their count.
  int SampleMetaBatch(const MultiTaskReplay& rl_buffers, const MultiTaskReplay& encoder_buffers);
  double EncoderAndCriticStep(int slots);
  void ActorStep(int slots);
  void CopyContext(const ReplayBuffer& buffer, int64_t n, Rng& rng, float* out) const;
  void ActWithZ(nn::ConstMatrixView obs, const nn::RowMatrix& z, ActionMode mode,
                std::span<Rng> rngs, nn::MatrixView actions);
  void InferOne(const float* context, int64_t n, Rng& rng, float* z);

  PearlConfig config_;
  SacConfig sac_config_;
  PearlDims dims_;
  std::unique_ptr<SacLearner> sac_;  // one learner over [s | z]; batch = meta_batch x batch
  nn::ParamSet encoder_params_;
  std::unique_ptr<nn::ContextEncoder> encoder_;
  std::unique_ptr<nn::Adam> encoder_adam_;
  std::unique_ptr<dist::Communicator> own_comm_;  // one process: the local one
  dist::Communicator* comm_;
  dist::Block block_;
  Rng task_rng_;                    // the meta-batches' tasks, the same on every rank
  int64_t updates_ = 0;             // numbers the slots' streams
  std::vector<int> slot_task_;      // (meta_batch) the last meta-batch's tasks, sorted
  std::vector<int64_t> starts_;     // (ranks + 1) every rank's first slot, then meta_batch
  std::vector<Rng> z_streams_, actor_streams_;  // (this rank's slots)
  std::vector<Rng> eval_rng_;  // (eval envs) reset at every ResetContext
  double last_kl_ = 0.0, encoder_seconds_ = 0.0, reduce_seconds_ = 0.0;

  // workspace of Update, sized once
  StackedBatch narrow_;  // (meta_batch x batch) rows as stored
  StackedBatch wide_;    // (1 x meta_batch*batch) with z appended to obs and next_obs
  nn::RowMatrix context_;  // (meta_batch*embedding_batch x context_dim)
  std::vector<int64_t> offsets_;
  nn::ContextEncoderCache train_cache_, act_cache_;
  nn::RowMatrix d_obs_;  // (meta_batch*batch x obs_dim+latent)
  nn::RowMatrix d_z_;    // (meta_batch x latent)
  std::vector<float> parts_;   // (this rank's slots x part size) per-slot gradients
  std::vector<float> summed_;  // (part size) their tree sum over all slots
  std::vector<double> slot_terms_;  // (this rank's slots x 2) squared errors, KL
  // acting
  nn::RowMatrix collect_z_, eval_z_;  // (envs x latent)
  nn::RowMatrix wide_obs_;            // (envs x obs_dim+latent)
  nn::RowMatrix act_context_;         // (embedding_batch x context_dim)
  std::vector<std::vector<float>> eval_context_;  // per eval env, row after row
  std::vector<int> eval_episodes_;
};

}  // namespace apb::rl
