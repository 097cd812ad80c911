// Synthetic per-task datasets for the Meta-DT tests: `episodes` episodes of `length` steps
// whose reward is sign * a[0] (the sign is the task: only the context tells a decoder which),
// observations uniform in [-1, 1], actions uniform in [-bound, bound].
#pragma once

#include <cstdint>

#include "common/rng.h"
#include "storage/dataset.h"

namespace apb::rl::testing {

inline storage::Dataset SignTask(float sign, int episodes, int length, int64_t ds, int64_t da,
                                 uint64_t seed, double bound = 1.0) {
  storage::Dataset d;
  d.info.task_family = "point-reach";
  d.info.task_param = sign;
  d.info.obs_dim = ds;
  d.info.act_dim = da;
  Rng rng(seed);
  for (int e = 0; e < episodes; ++e) {
    d.episode_starts.push_back(d.size());
    for (int t = 0; t < length; ++t) {
      for (int64_t j = 0; j < ds; ++j) d.observations.push_back(float(rng.Uniform(-1, 1)));
      for (int64_t j = 0; j < ds; ++j) d.next_observations.push_back(float(rng.Uniform(-1, 1)));
      for (int64_t j = 0; j < da; ++j) d.actions.push_back(float(rng.Uniform(-bound, bound)));
      d.rewards.push_back(sign * d.actions[d.actions.size() - da]);
      d.terminals.push_back(0);
      d.timeouts.push_back(t + 1 == length);
    }
  }
  return d;
}

}  // namespace apb::rl::testing
