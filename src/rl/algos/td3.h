// TD3 (Fujimoto et al. 2018) for T learners in lockstep: T tasks (or T seeds of one task), each
// with its own actor adapters, twin critic, targets and replay buffer. The actor is the APB
// policy a = tanh(h_k(f(g_k(s)))); with `shared_backbone` the T tasks share f (APB
// meta-training, Algorithm 1), otherwise every learner owns its f (independent TD3 runs). All T
// updates run as one batched computation: one stacked minibatch, grouped GEMMs per task, and
// for a shared backbone one GEMM over all rows.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/config_fields.h"
#include "common/rng.h"
#include "nn/adam.h"
#include "nn/apb_policy.h"
#include "nn/twin_critic.h"
#include "rl/replay_buffer.h"

namespace apb::dist {
class Communicator;
}

namespace apb::rl {

struct Td3Config {
  int num_tasks = 1;                         // T learners stepping together
  int obs_dim = 0;
  int act_dim = 0;
  std::vector<int64_t> hidden = {256, 256};  // actor backbone and critic widths
  bool shared_backbone = false;              // one f for all T tasks (APB meta-training)
  int batch_size = 256;                      // rows per task per update
  double discount = 0.99;
  float tau = 0.005f;                        // polyak rate of every target
  double policy_noise = 0.2;                 // target-policy smoothing noise σ
  double noise_clip = 0.5;
  int policy_delay = 2;                      // actor and target update every this many updates
  float actor_lr = 3e-4f;                    // adapters g, h (and f when not shared)
  float backbone_lr = 3e-4f;                 // the backbone f
  float critic_lr = 3e-4f;
  uint64_t seed = 0;
  // When the tasks are split over processes: this learner's tasks are [first_task, first_task
  // + num_tasks) of total_tasks (0: num_tasks), and `comm` adds the shared backbone's gradient
  // over all of them (nn/apb_policy.h). Set by the run, not settable.
  int first_task = 0;
  int total_tasks = 0;
  dist::Communicator* comm = nullptr;

  // Throws apb::Error naming the field.
  void Validate() const;
};

// The settable fields (num_tasks, obs_dim, act_dim, shared_backbone and seed come from the run).
template <class V>
void VisitFields(Td3Config& c, V& v) {
  v.Field("hidden", c.hidden, {.lo = 1, .hi = 4096, .min_size = 1, .max_size = 16});
  v.Field("batch_size", c.batch_size, {.lo = 1, .hi = 1 << 16});
  v.Field("discount", c.discount, {.lo = 0, .hi = 1});
  v.Field("tau", c.tau, {.lo = 0, .hi = 1, .lo_open = true});
  v.Field("policy_noise", c.policy_noise, {.lo = 0, .hi = 100});
  v.Field("noise_clip", c.noise_clip, {.lo = 0, .hi = 100});
  v.Field("policy_delay", c.policy_delay, {.lo = 1, .hi = 1e6});
  v.Field("actor_lr", c.actor_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("critic_lr", c.critic_lr, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("backbone_lr", c.backbone_lr, {.lo = 0, .hi = 100});
}

// What one Update did (means over tasks).
struct Td3UpdateStats {
  double critic_loss = 0.0;  // mean over tasks of mse(Q1, y) + mse(Q2, y)
  double actor_loss = 0.0;   // mean over tasks of -mean Q1(s, π(s)); 0 when not updated
  double mean_q = 0.0;
  bool actor_updated = false;
};

// Wall time spent in each stage of Update, summed over all updates so far.
struct Td3Timing {
  double sample = 0, targets = 0, critic = 0, actor = 0, polyak = 0;
  double Total() const { return sample + targets + critic + actor + polyak; }
};

class Td3 {
 public:
  explicit Td3(const Td3Config& config);

  // Deterministic actions a = π_k(s); rows grouped by task, rows_per_task each (1 when
  // acting in the lockstep batch, k for k evaluation episodes per task).
  // obs: (num_tasks*rows_per_task x obs_dim); actions: (num_tasks*rows_per_task x act_dim).
  void Act(nn::ConstMatrixView obs, int64_t rows_per_task, nn::MatrixView actions);

  // One TD3 update of every learner from its replay buffer.
  Td3UpdateStats Update(const MultiTaskReplay& replay);

  // The TD targets y = r + γ (1 - terminated) min(Q1', Q2')(s', a') of a batch; read them
  // with targets(). Update calls it; public so tests can check it on a hand-made batch.
  void ComputeTargets(const StackedBatch& batch);
  nn::ConstMatrixView targets() const { return nn::View(target_y_); }  // (rows x 1)

  const Td3Config& config() const { return config_; }
  int TotalTasks() const { return config_.total_tasks > 0 ? config_.total_tasks : config_.num_tasks; }
  nn::ApbPolicy& actor() { return *actor_; }
  const nn::ApbPolicy& actor() const { return *actor_; }
  nn::ApbPolicy& actor_target() { return *actor_target_; }
  nn::TwinCritic& critic() { return *critic_; }
  nn::TwinCritic& critic_target() { return *critic_target_; }
  nn::Adam& actor_adam() { return *actor_adam_; }
  nn::Adam& critic_adam() { return *critic_adam_; }
  int64_t num_updates() const { return num_updates_; }
  const Td3Timing& timing() const { return timing_; }
  void set_num_updates(int64_t n) { num_updates_ = n; }
  std::vector<Rng>& sample_rngs() { return sample_rng_; }
  std::vector<Rng>& noise_rngs() { return noise_rng_; }
  const std::vector<Rng>& sample_rngs() const { return sample_rng_; }
  const std::vector<Rng>& noise_rngs() const { return noise_rng_; }

 private:
  double CriticStep(const StackedBatch& batch, double* mean_q);
  double ActorStep(const StackedBatch& batch);

  Td3Config config_;
  std::unique_ptr<nn::ApbPolicy> actor_, actor_target_;
  std::unique_ptr<nn::TwinCritic> critic_, critic_target_;
  std::unique_ptr<nn::Adam> actor_adam_, critic_adam_;
  std::vector<Rng> sample_rng_, noise_rng_;  // (num_tasks) each
  int64_t num_updates_ = 0;
  Td3Timing timing_;

  // workspace, sized once for num_tasks * batch_size rows
  StackedBatch batch_;
  nn::ApbPolicyCache act_cache_, actor_cache_, target_actor_cache_;
  nn::TwinCriticCache critic_cache_, target_critic_cache_;
  nn::RowMatrix next_action_;  // (rows x act_dim) smoothed target action
  nn::RowMatrix target_y_;     // (rows x 1) TD target
  nn::RowMatrix d_q1_, d_q2_;  // (rows x 1)
  nn::RowMatrix d_action_;     // (rows x act_dim)
};

}  // namespace apb::rl
