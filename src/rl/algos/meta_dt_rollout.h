// Meta-DT's test stage on one task (baselines.md §7.1 "Test"; train_meta_dt.py L288-380):
// successive episodes on the task, no gradient step. At every step z is re-inferred by the
// frozen world model from the last h transitions of the episode (zero-padded at its start),
// the decision transformer reads the last K steps (left-padded) and its action of the last
// step is taken; the return-to-go starts at the target return (over the return scale) and
// drops by each reward. Episode 0 is zero-shot (no prompt); every later episode is prompted
// from the agent's own earlier episodes on the task: one of the 3 of highest return at random,
// its k-step segment drawn with probability proportional to the world model's error there
// (rl/dt_segments.h's prompt rule, over the agent's own episodes). With a prompt dataset (a
// training task's, as the reference prompts its training tasks) every episode, the first
// included, is prompted from that dataset by the same rule instead.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "common/rng.h"
#include "nn/decision_transformer.h"
#include "rl/algos/meta_dt_world_model.h"
#include "sim/batch_sim.h"
#include "storage/dataset.h"

namespace apb::rl {

struct MetaDtTestConfig {
  int episodes = 5;              // successive episodes on the task: the adaptation curve
  int horizon = 0;               // steps per episode; 0: the family's
  double target_return = 0;      // unscaled (the training datasets' max return)
  double return_scale = 500;     // the divisor of stage 2
  int64_t max_timestep = 200;    // stage 2's timestep table
  uint64_t seed = 0;             // environment and prompt draws
  // Prompts from this dataset (of the task's family and widths); null: self-guided.
  const storage::Dataset* prompt_data = nullptr;
};

struct MetaDtTestResult {
  std::vector<double> returns;  // (episodes) undiscounted return of every episode
  storage::Dataset history;     // every episode's transitions, one episode each
};

// Runs the test on `sim` (one environment, its task set). `state_mean`, `state_std`: stage
// 2's normalisation. Deterministic: the same seed gives the same bits on any thread count.
MetaDtTestResult RunMetaDtTest(const nn::DecisionTransformer& dt, const MetaDtWorldModel& wm,
                               std::span<const float> state_mean, std::span<const float> state_std,
                               const MetaDtTestConfig& config, sim::BatchSim& sim);

}  // namespace apb::rl
