// Producing datasets: `Collect` rolls a one-task actor (rl/collect_actor.h) out on a BatchSim
// (num_envs episodes at once) and writes whole episodes, env by env, so every episode is
// contiguous in the file; `TransitionDumper` appends every transition an off-policy loop
// collects, one dataset file per learner.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nn/apb_policy.h"
#include "rl/collect_actor.h"
#include "rl/off_policy_loop.h"
#include "sim/batch_sim.h"
#include "storage/dataset.h"

namespace apb::rl {

// Flag limits: the round buffers hold num_envs x horizon rows.
inline constexpr int64_t kMaxCollectTransitions = int64_t{1} << 40;
inline constexpr int kMaxCollectEnvs = 1 << 12;

struct CollectConfig {
  std::string family;
  double param = 0.0;
  int64_t transitions = 100000;  // exactly this many rows are written
  int horizon = 0;               // episode length cap, 1..family horizon; 0: the family's
  int num_envs = 16;
  uint64_t seed = 0;             // environment e draws from Rng(seed, e), its actions from
                                 // Rng(seed, kCollectActionStream + e)
  int num_threads = 0;           // 0: oneTBB's default
  std::string policy_source;     // recorded in the file
  bool never_terminate = false;  // episodes run to the horizon (sim/task_family.h)

  void Validate() const;  // throws apb::Error naming the flag
};

inline constexpr uint64_t kCollectActionStream = 0xac7'0000'0000ULL;

struct CollectStats {
  int64_t episodes = 0;             // episodes written (the last may be cut)
  int64_t complete_episodes = 0;    // ended by termination or the horizon
  double mean_return = 0.0;         // over complete episodes
  double min_return = 0.0, max_return = 0.0;  // over complete episodes
};

// Rolls `actor` out and writes config.transitions transitions to `out`. An episode cut by the
// transition budget ends with timeouts = 1.
CollectStats Collect(CollectActor& actor, const CollectConfig& config,
                     storage::DatasetWriter* out);

// A one-task copy of task `task` of a (possibly multi-task) policy.
std::unique_ptr<nn::ApbPolicy> ExtractTask(const nn::ApbPolicy& policy, int task);

// The dataset file of learner k out of num_learners: `path` itself for one learner,
// else "<stem>-learner<k><ext>".
std::string LearnerDatasetPath(const std::string& path, int learner, int num_learners);

class TransitionDumper {
 public:
  // One writer per learner; params: (num_learners) task parameters.
  TransitionDumper(const std::string& path, const std::string& family,
                   const std::vector<double>& params, uint64_t seed, int obs_dim, int act_dim,
                   int horizon, const storage::DatasetOptions& options = {});
  void Add(const TransitionRows& rows);  // one row per learner
  void Close();                          // renames every file into place

 private:
  std::vector<std::unique_ptr<storage::DatasetWriter>> writers_;
};

}  // namespace apb::rl
