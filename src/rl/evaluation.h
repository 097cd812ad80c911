// The evaluation protocol every method shares (apb.md §8): a separate batch of environments,
// undiscounted episodic returns, deterministic or sampled actions, and either fresh episodes
// side by side (each from a fresh task context) or consecutive episodes in one environment per
// learner with the policy's task context carried across them (methods that infer a task
// latent across episodes: PEARL, VariBAD). All evaluations of a run use the same streams, so
// the curve is the same for any thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"
#include "nn/tensor.h"
#include "rl/training_run.h"
#include "sim/batch_sim.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

enum class ActionMode { kDeterministic, kSampled };

struct EvalProtocol {
  int episodes = 5;  // per learner
  ActionMode mode = ActionMode::kDeterministic;
  bool carry_context = false;
  // Episodes end after this many steps at most (0: the family's horizon); behaviour cloning
  // evaluates at a horizon of its own (apb.md §7). Side by side only.
  int horizon = 0;
};

// One lockstep step of a batch of environments, one row per environment.
struct StepRows {
  int num_envs = 0, obs_dim = 0, act_dim = 0;
  std::span<const float> obs;           // (num_envs x obs_dim) before the step
  std::span<const float> action;        // (num_envs x act_dim)
  std::span<const float> reward;        // (num_envs)
  std::span<const float> next_obs;      // (num_envs x obs_dim), the final one where an episode ended
  std::span<const uint8_t> terminated;  // (num_envs)
  std::span<const uint8_t> truncated;   // (num_envs)
};

// A policy under evaluation. Rows are grouped by learner, rows_per_learner each.
class EvalPolicy {
 public:
  virtual ~EvalPolicy() = default;
  // obs: (num_learners*rows_per_learner x obs_dim); actions: (same rows x act_dim). Sampled
  // actions draw from rngs, one stream per row.
  virtual void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                   std::span<Rng> rngs, nn::MatrixView actions) = 0;
  // Task-context hooks for methods that infer the task from experience (default: none):
  // every environment starts from an empty context, then sees its own transitions.
  virtual void ResetContext(int num_envs) {}
  virtual void ObserveContext(const StepRows& step) {}
};

class Evaluator {
 public:
  // params: one task parameter per learner. The environments draw from seed-derived streams
  // of their own; first_learner is the global index of learner 0 when the learners are split
  // over processes, so that every learner's streams are the same wherever it runs.
  Evaluator(const std::string& family, const std::vector<double>& params,
            const EvalProtocol& protocol, uint64_t seed, int num_threads,
            const sim::SimOptions& options = {}, int first_learner = 0);

  EvalPoint Run(EvalPolicy& policy, int64_t step);

  const EvalProtocol& protocol() const { return protocol_; }
  // Returns of every episode of the last Run: (num_learners x episodes), in episode order.
  const std::vector<double>& episode_returns() const { return episode_returns_; }

  // Checkpoint state: the environments and the action streams; envs_are_learners as in
  // rl/sim_state_file.h (false: an evaluator that only rank 0 runs).
  void Save(h5::File& f, const std::string& group, bool envs_are_learners = true) const;
  void Load(const h5::File& f, const std::string& group);

 private:
  void RunSideBySide(EvalPolicy& policy);
  void RunConsecutive(EvalPolicy& policy);
  void StepOnce(EvalPolicy& policy, int64_t rows_per_learner);

  EvalProtocol protocol_;
  int num_learners_;
  std::unique_ptr<sim::BatchSim> sim_;
  std::vector<Rng> action_rng_;        // (num_envs)
  std::vector<double> episode_returns_;  // (num_learners x episodes)
  nn::RowMatrix obs_, actions_, next_obs_;  // (num_envs x dim)
};

}  // namespace apb::rl
