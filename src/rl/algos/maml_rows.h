// The private parts of MamlLearner that its two source files share: a rollout regrouped by
// task with its advantages, and the per-thread scratch (rl/algos/maml.cc: acting, rollouts,
// files; rl/algos/maml_outer.cc: the TRPO outer step through the inner step).
#pragma once

#include <cstdint>
#include <vector>

#include "rl/algos/maml.h"

namespace apb::rl {

// One rollout regrouped by task (task k: rows [k per, (k + 1) per), its environments at every
// step, time major), with the baseline's advantages.
struct MamlLearner::TaskRows {
  int64_t per = 0;
  nn::RowMatrix obs, next_obs, act;            // (K per x dim)
  std::vector<int64_t> order, t, next_t;       // (K per): rollout row, step in the episode
  std::vector<float> ret, value, next_value, adv, w;  // (K per) grouped
  std::vector<float> ret_ro, value_ro, next_ro, adv_ro, gae_ret_ro;  // (rows) rollout order
  std::vector<int64_t> t_ro;                   // (rows)
  std::vector<LinearBaseline> baselines;       // (K)
};

struct MamlLearner::Scratch {
  InnerScratch inner;
  std::vector<float> p, q, lp;
};

}  // namespace apb::rl
