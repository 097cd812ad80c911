// What the off-policy loop (rl/off_policy_loop.h) needs of an algorithm that learns from replay
// buffers: TD3 and APB (rl/algos/td3_learner.h), SAC (rl/algos/sac_learner.h), later PEARL.
// A learner holds num_learners independent learners (tasks or seeds) that act and update in
// lockstep; learner k acts in the loop's environment k and learns from replay buffer k.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"
#include "nn/tensor.h"
#include "rl/evaluation.h"
#include "rl/replay_buffer.h"

namespace apb::h5 {
class File;
}
namespace apb::dist {
class Communicator;
}

namespace apb::rl {

// The sizes a learner is built for: they come from the loop's environments. A run split over
// processes (dist/communicator.h) gives each a contiguous block of the learners: this process
// holds learners [first_learner, first_learner + num_learners) of total_learners, and every
// learner draws the streams of its global index wherever it runs.
struct LearnerDims {
  int num_learners = 1;
  int obs_dim = 0;
  int act_dim = 0;
  uint64_t seed = 0;
  int first_learner = 0;
  int total_learners = 0;                 // 0: num_learners (one process)
  dist::Communicator* comm = nullptr;     // null: one process

  int total() const { return total_learners > 0 ? total_learners : num_learners; }
};

class OffPolicyLearner : public EvalPolicy {
 public:
  // The loop has made its exploration streams (one per learner): draw what acting needs before
  // the first step (e.g. a first parameter perturbation).
  virtual void Start(std::span<Rng> explore_rngs) {}

  // Training actions (exploration included) for the loop's environments after its random
  // phase. obs: (num_learners x obs_dim); actions: (num_learners x act_dim); rngs: the loop's
  // exploration stream of each learner.
  virtual void Explore(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) = 0;

  // One update of every learner from its replay buffer; returns the main loss (mean over
  // learners) for the progress line.
  virtual double Update(const MultiTaskReplay& replay) = 0;

  // Learner k's training episode number `episodes` (1-based) has just ended; `rng` is its
  // exploration stream (periodic resets).
  virtual void OnEpisodeEnd(int learner, int64_t episodes, Rng& rng) {}
  // Learner k's next episode starts, after the updates of the step that ended the last one
  // (a block's updates included): what it acts with is drawn now (a new perturbation).
  virtual void OnEpisodeStart(int learner, Rng& rng) {}

  // Checkpoint state: networks, optimisers, random streams, counters, below `group`.
  virtual void Save(h5::File& f, const std::string& group) const = 0;
  virtual void Load(const h5::File& f, const std::string& group) = 0;

  // The policy file of the learners, trained on `family` with one task parameter each.
  virtual void SavePolicy(const std::string& path, const std::string& family,
                          const std::vector<double>& params) const = 0;

  // Wall time of the updates so far, in total and as "stage 1.23, stage 4.56" for the log.
  virtual double LearningSeconds() const = 0;
  virtual std::string LearningStages() const = 0;
};

}  // namespace apb::rl
