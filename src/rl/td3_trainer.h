// The TD3 training loop for T learners in lockstep on one BatchSim: random actions for the
// first start_steps, then the deterministic policy plus Gaussian action noise; one update of
// every learner per environment step; deterministic evaluation every eval_every steps on
// eval_episodes episodes per learner (apb.md §8). Reports progress and the curve as data.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "rl/adapter_reset.h"
#include "rl/param_noise.h"
#include "rl/replay_buffer.h"
#include "rl/td3.h"
#include "sim/batch_sim.h"

namespace apb::rl {

struct Td3RunConfig {
  std::string family = "halfcheetah";
  std::vector<double> params = {0.0};  // one task parameter per learner
  int64_t steps = 100000;              // environment steps per learner
  int64_t start_steps = 25000;         // uniform random actions before this step
  std::string explore = "action";      // "action": Gaussian action noise; "param": parameter noise
  double expl_noise = 0.1;             // Gaussian action noise σ
  ParamNoiseConfig param_noise;        // used with explore = "param"
  ResetConfig reset;                   // periodic reset of a group (every_episodes 0: off)
  int64_t buffer_size = 200000;        // per learner
  // Update schedule. block_episodes == 0: one update per environment step (TD3). Otherwise
  // blocks: collect block_episodes episodes per learner, then run block_updates updates
  // (the APB adaptation schedule, apb.md §4).
  int block_episodes = 0;
  int block_updates = 0;
  int64_t eval_every = 2000;
  int eval_episodes = 5;
  uint64_t seed = 0;
  int num_threads = 0;                 // simulation and learning; 0: oneTBB's default
  Td3Config td3;                       // num_tasks, obs_dim, act_dim and seed are filled in

  void Validate() const;
};

struct EvalPoint {
  int64_t step = 0;
  std::vector<double> returns;  // (num_learners) mean undiscounted return over the episodes
  double Mean() const;
};

// The transitions of one lockstep step, one row per learner (what went into the replay buffers).
struct TransitionRows {
  int64_t step = 0;  // environment step of this transition (1-based)
  int num_learners = 0, obs_dim = 0, act_dim = 0;
  std::span<const float> obs;            // (num_learners x obs_dim)
  std::span<const float> action;         // (num_learners x act_dim)
  std::span<const float> reward;         // (num_learners)
  std::span<const float> next_obs;       // (num_learners x obs_dim)
  std::span<const uint8_t> terminated;   // (num_learners)
  std::span<const uint8_t> truncated;    // (num_learners)
};

struct Td3Progress {
  int64_t step = 0, total = 0;
  double seconds = 0.0;           // since the run started
  // rates over the last minute (last 5 minutes with a block schedule)
  double steps_per_s = 0.0;       // lockstep steps per second
  double env_steps_per_s = 0.0;   // all learners together
  double updates_per_s = 0.0;     // task-updates (learner updates) per second
  double last_critic_loss = 0.0;
  const EvalPoint* last_eval = nullptr;
};

// Where a run's wall time went (seconds, summed since construction).
struct Td3RunTiming {
  double simulation = 0.0;  // BatchSim::Step of the training environments
  double evaluation = 0.0;  // deterministic evaluation episodes
  Td3Timing learning;       // the updates, stage by stage
};

class Td3Trainer {
 public:
  explicit Td3Trainer(const Td3RunConfig& config);

  // Runs until config.steps, calling on_progress about every `progress_seconds` and on_eval
  // after every evaluation (either may be empty).
  void Run(const std::function<void(const Td3Progress&)>& on_progress,
           const std::function<void(const EvalPoint&)>& on_eval = {},
           double progress_seconds = 1.0);

  // Changes the actor before training (load or freeze a backbone, re-initialise adapters);
  // the target and the acting copy are synchronised afterwards.
  void PrepareActor(const std::function<void(nn::ApbPolicy&)>& change);

  // Called with every step's transitions (e.g. to dump them to a dataset); empty: none.
  void set_transition_sink(std::function<void(const TransitionRows&)> sink) {
    transition_sink_ = std::move(sink);
  }

  // Checkpoints (td3_trainer_checkpoint.cc): everything the rest of the run depends on — the
  // networks, targets and Adam moments, replay buffers, simulator and RNG states, counters,
  // noise scales and the curve so far — written to `path` atomically (a crash mid-write
  // keeps the previous file). `run_description` names the run (its resolved config);
  // LoadCheckpoint refuses a checkpoint whose description differs (compared through
  // `identity` when given, e.g. to ignore the step budget), or for another frozen state of the
  // actor, or past config.steps; on any error it leaves the trainer unusable (build a new one).
  // A trainer built with the same config and prepared the same way, then loaded, continues
  // bit-identically to the run that wrote the checkpoint; with a larger config.steps it
  // continues as the longer run would have (exactly so when the checkpoint's step budget was a
  // multiple of eval_every, so that no extra final evaluation is in the curve).
  void SaveCheckpoint(const std::string& path, const std::string& run_description) const;
  void LoadCheckpoint(const std::string& path, const std::string& run_description,
                      const std::function<std::string(const std::string&)>& identity = {});
  // Run calls `hook` after every `every` steps, after that step's evaluation, and once more
  // when it ends between two such steps; every = 0: never.
  void set_checkpoint_hook(int64_t every, std::function<void()> hook) {
    checkpoint_every_ = every;
    checkpoint_hook_ = std::move(hook);
  }

  // Deterministic evaluation now: mean return over eval_episodes episodes per learner.
  EvalPoint Evaluate();

  const std::vector<EvalPoint>& curve() const { return curve_; }
  // Episodes finished per learner, and the σ of its parameter noise (explore = "param").
  int64_t episodes(int learner) const { return episodes_[learner]; }
  const ParamNoise* param_noise() const { return param_noise_.get(); }
  nn::ApbPolicy* acting_policy() { return acting_.get(); }
  const Td3RunConfig& config() const { return config_; }
  Td3& td3() { return *td3_; }
  const MultiTaskReplay& replay() const { return *replay_; }
  int64_t step() const { return step_; }
  Td3RunTiming timing() const { return {sim_seconds_, eval_seconds_, td3_->timing()}; }

 private:
  void StepOnce();
  void SelectActions();
  void OnEpisodeEnd(int learner);
  void AdaptParamNoise();
  void UpdateOnce();

  Td3RunConfig config_;
  std::unique_ptr<sim::BatchSim> sim_, eval_sim_;
  std::unique_ptr<MultiTaskReplay> replay_;
  std::unique_ptr<Td3> td3_;
  std::vector<Rng> explore_rng_;  // (num_learners) action noise, perturbations, resets
  std::vector<int64_t> episodes_;  // (num_learners) finished episodes
  std::vector<int64_t> block_start_;  // (num_learners) episodes_ when the current block began
  std::unique_ptr<ParamNoise> param_noise_;
  std::unique_ptr<nn::ApbPolicy> acting_;  // perturbed copy of the actor (explore = "param")
  nn::ApbPolicyCache acting_cache_, adapt_clean_cache_, adapt_noisy_cache_;
  std::unique_ptr<StackedBatch> adapt_batch_;
  std::vector<Rng> adapt_rng_;     // (num_learners) states for the adaptive rule
  int64_t step_ = 0, updates_ = 0;
  double last_critic_loss_ = 0.0;
  double sim_seconds_ = 0.0, eval_seconds_ = 0.0;
  std::vector<EvalPoint> curve_;
  std::function<void(const TransitionRows&)> transition_sink_;
  int64_t checkpoint_every_ = 0;
  std::function<void()> checkpoint_hook_;
  // workspace (num_learners x dim)
  nn::RowMatrix obs_, next_obs_, actions_;
  nn::RowMatrix eval_actions_;  // (num_learners*eval_episodes x act_dim)
};

}  // namespace apb::rl
