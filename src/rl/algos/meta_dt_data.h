// Meta-DT's stage 0, the datasets (baselines.md §7.1; the reference's train_data_collection.py
// and get_datasets.py): one SAC per training task, in lockstep (rl/algos/sac.h), its policy
// saved and evaluated every `checkpoint_every` steps; per task the "medium" checkpoint
// (ChooseMediumCheckpoint) rolled out with sampled actions for `episodes` episodes of `horizon`
// steps that never terminate. `apb meta-dt collect` runs it (src/tool/cmd_meta_dt_collect.cc);
// the preset's keys sit in its [collect] table.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "rl/algos/sac.h"
#include "sim/registry.h"

namespace apb::rl {

struct MetaDtDataConfig {
  std::string family = "cheetah-vel";
  std::vector<double> params;      // the training tasks; empty: `tasks` drawn with `seed`
  int tasks = 45;                  // num_train_tasks
  int64_t sac_steps = 500000;      // num_steps, per task
  int64_t reduced_sac_steps = 0;   // the reduced budget (--reduced); 0: none
  int64_t start_steps = 2000;      // uniform random actions first
  int64_t buffer_size = 10000;     // replay_size, per task
  int64_t checkpoint_every = 4000; // save_freq: a policy file and an evaluation
  int eval_episodes = 5;           // num_eval_episodes (deterministic actions)
  int episodes = 100;              // per task in its dataset (max_train_eposides)
  int horizon = 200;               // steps per episode (max_episode_steps)
  uint64_t seed = 0;
  SacConfig sac;                   // [collect.sac]
};

template <class V>
void VisitFields(MetaDtDataConfig& c, V& v) {
  v.Field("family", c.family, {.choices = sim::FamilyNames()});
  v.Field("params", c.params, {.lo = -1e6, .hi = 1e6, .max_size = 4096});
  v.Field("tasks", c.tasks, {.lo = 1, .hi = 4096});
  v.Field("sac_steps", c.sac_steps, {.lo = 1, .hi = 1e10, .identity = false});
  v.Field("reduced_sac_steps", c.reduced_sac_steps, {.lo = 0, .hi = 1e10, .identity = false});
  v.Field("start_steps", c.start_steps, {.lo = 0, .hi = 1e10});
  v.Field("buffer_size", c.buffer_size, {.lo = 1, .hi = 1e8});
  v.Field("checkpoint_every", c.checkpoint_every, {.lo = 1, .hi = 1e10});
  v.Field("eval_episodes", c.eval_episodes, {.lo = 1, .hi = 10000});
  v.Field("episodes", c.episodes, {.lo = 1, .hi = 1e6});
  v.Field("horizon", c.horizon, {.lo = 1, .hi = 1e6});
  v.Field("seed", c.seed, {.lo = 0, .hi = 9.0e15});
  v.Section("sac", c.sac);
}

// The SAC stage of a stage-0 config: the loop over the training tasks `params`, `steps` per
// task, an evaluation every checkpoint_every steps, episodes that never terminate.
SacRunConfig MetaDtSacConfig(const MetaDtDataConfig& c, const std::vector<double>& params,
                             int64_t steps, int num_threads);

// One task's medium checkpoint. With R_first and R_final the evaluation returns at the first
// and the last checkpoint, it is the checkpoint whose return is nearest R_first + (R_final -
// R_first) / 2 (the earliest on a tie): "about half the final return", measured from the
// first checkpoint's so that it also means something for negative returns (cheetah-vel).
struct MediumCheckpoint {
  int index = 0;  // into the checkpoints
  double target = 0.0;
};
// returns: (checkpoints) the task's evaluation return at each checkpoint, in step order.
MediumCheckpoint ChooseMediumCheckpoint(std::span<const double> returns);

// Environments stepped at once to collect `episodes` episodes: the largest divisor of episodes
// up to 25, so that every round is whole.
int CollectEnvsFor(int episodes);

}  // namespace apb::rl
