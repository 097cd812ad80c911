// The off-policy training loop: num_learners learners (tasks or seeds) act in lockstep in one
// BatchSim, each with its replay buffer; uniform random actions for the first start_steps, then
// the learner's exploration; one update per environment step, or blocks of collect-then-update
// (the APB adaptation schedule, apb.md §4); evaluation every eval_every steps with the shared
// protocol (rl/evaluation.h). The algorithm is the OffPolicyLearner: TD3 and APB, SAC.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "dist/communicator.h"
#include "rl/evaluation.h"
#include "rl/off_policy_learner.h"
#include "rl/replay_buffer.h"
#include "rl/training_run.h"
#include "sim/batch_sim.h"
#include "sim/registry.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

struct OffPolicyConfig {
  std::string family = "halfcheetah";
  std::vector<double> params = {0.0};  // one task parameter per learner
  int64_t steps = 100000;              // environment steps per learner
  int64_t start_steps = 25000;         // uniform random actions before this step
  int64_t buffer_size = 200000;        // per learner
  // Update schedule. block_episodes == 0: one update per environment step. Otherwise blocks:
  // collect block_episodes episodes per learner, then run block_updates updates.
  int block_episodes = 0;
  int block_updates = 0;
  int64_t eval_every = 2000;
  int eval_episodes = 5;
  bool never_terminate = false;        // episodes run to the horizon (baselines that assume it)
  uint64_t seed = 0;
  int num_threads = 0;                 // simulation and learning; 0: oneTBB's default

  // Throws apb::Error naming the field.
  void Validate() const;
};

template <class V>
void VisitFields(OffPolicyConfig& c, V& v) {
  v.Field("family", c.family, {.choices = sim::FamilyNames()});
  v.Field("params", c.params, {.lo = -1e6, .hi = 1e6, .min_size = 1, .max_size = 4096});
  v.Field("steps", c.steps, {.lo = 1, .hi = 1e10, .identity = false});
  v.Field("start_steps", c.start_steps, {.lo = 0, .hi = 1e10});
  v.Field("buffer_size", c.buffer_size, {.lo = 1, .hi = 1e8});
  v.Field("block_episodes", c.block_episodes, {.lo = 0, .hi = 1e6});
  v.Field("block_updates", c.block_updates, {.lo = 0, .hi = 1e8});
  v.Field("eval_every", c.eval_every, {.lo = 1, .hi = 1e10});
  v.Field("eval_episodes", c.eval_episodes, {.lo = 1, .hi = 10000});
  v.Field("never_terminate", c.never_terminate, {});
  v.Field("seed", c.seed, {.lo = 0, .hi = 9.0e15});
  v.Field("threads", c.num_threads, {.lo = 0, .hi = 4096, .identity = false});
}

// The transitions of one lockstep step, one row per learner (what went into the replay
// buffers), with the step number (1-based).
struct TransitionRows : StepRows {
  int64_t step = 0;
};

class OffPolicyLoop : public TrainingRun {
 public:
  // The learner must have been built for LearnerDimsFor(config, comm). With a communicator of
  // several ranks this process runs its block of the learners (dist/tree_sum.h: BlockOfRank);
  // every rank's curve holds every learner's returns. Checkpoints are collective: every rank
  // calls SaveCheckpoint and LoadCheckpoint, and rank 0 alone writes or reads the file (the
  // one a single process would write; the path and run are rank 0's). The transition sink is
  // a one-process feature for now.
  OffPolicyLoop(const OffPolicyConfig& config, std::unique_ptr<OffPolicyLearner> learner,
                dist::Communicator* comm = nullptr);
  ~OffPolicyLoop() override;

  void Run(const std::function<void(const RunProgress&)>& on_progress,
           const std::function<void(const EvalPoint&)>& on_eval = {},
           double progress_seconds = 1.0) override;
  // Evaluation now, with the run's protocol.
  EvalPoint Evaluate();

  int64_t step() const override { return step_; }
  int64_t total_steps() const override { return config_.steps; }
  const std::vector<EvalPoint>& curve() const override { return curve_; }
  const std::string& family() const override { return config_.family; }
  const std::vector<double>& params() const override { return config_.params; }
  void SaveCheckpoint(const std::string& path, const RunDescription& run) const override;
  void LoadCheckpoint(const std::string& path, const RunDescription& run) override;
  void SavePolicy(const std::string& path) const override;
  // DIR/replay_states.h5: up to 500 states of every learner's replay buffer, evenly spaced
  // through it (the inputs of `apb coverage`). Collective over MPI ranks; rank 0 writes.
  void WriteFinalFiles(const std::string& dir) const override;
  std::string TimingSummary() const override;

  // Called with every step's transitions (e.g. to dump them to a dataset); empty: none.
  void set_transition_sink(std::function<void(const TransitionRows&)> sink) {
    transition_sink_ = std::move(sink);
  }

  const OffPolicyConfig& config() const { return config_; }
  OffPolicyLearner& learner() { return *learner_; }
  const OffPolicyLearner& learner() const { return *learner_; }
  // The learner as its concrete type (a wrong type is a bug in the caller).
  template <class L>
  L& learner_as() {
    auto* l = dynamic_cast<L*>(learner_.get());
    APB_CHECK(l != nullptr);
    return *l;
  }
  const MultiTaskReplay& replay() const { return *replay_; }
  // The exploration stream of every learner (random phase, noise, perturbations, resets).
  std::span<Rng> explore_rngs() { return explore_rng_; }
  int64_t episodes(int learner) const { return episodes_[learner]; }
  double simulation_seconds() const { return sim_seconds_; }
  double evaluation_seconds() const { return eval_seconds_; }

 private:
  // The checkpoint's contents below the header, for this process's learners.
  void WriteState(h5::File& f) const;
  void ReadState(const h5::File& f);
  void StepOnce();
  void SelectActions();
  void UpdateOnce();

  bool distributed() const { return comm_ != nullptr && comm_->size() > 1; }

  OffPolicyConfig config_;
  std::unique_ptr<OffPolicyLearner> learner_;
  dist::Communicator* comm_;
  dist::Block block_;  // this process's learners (all of them in one process)
  std::unique_ptr<sim::BatchSim> sim_;
  std::unique_ptr<Evaluator> evaluator_;
  std::unique_ptr<MultiTaskReplay> replay_;
  std::vector<Rng> explore_rng_;      // (num_learners) random phase, exploration, resets
  std::vector<int64_t> episodes_;     // (num_learners) finished training episodes
  std::vector<int64_t> block_start_;  // (num_learners) episodes_ when the current block began
  int64_t step_ = 0, updates_ = 0;
  double last_loss_ = 0.0;
  double sim_seconds_ = 0.0, eval_seconds_ = 0.0;
  std::vector<EvalPoint> curve_;
  std::function<void(const TransitionRows&)> transition_sink_;
  nn::RowMatrix obs_, next_obs_, actions_;  // (num_learners x dim)
};

// The sizes a learner for this loop must be built with (the family's obs and action widths).
LearnerDims LearnerDimsFor(const OffPolicyConfig& config, dist::Communicator* comm = nullptr);

}  // namespace apb::rl
