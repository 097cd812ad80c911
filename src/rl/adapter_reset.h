// The periodic reset against primacy bias (Nikishin et al. 2022; apb.md §4): re-initialise one
// task's part of a parameter group and zero its Adam moments. The replay buffer is kept.
#pragma once

#include <string>

#include "common/config_fields.h"
#include "common/rng.h"
#include "nn/adam.h"
#include "nn/apb_policy.h"

namespace apb::rl {

struct ResetConfig {
  int every_episodes = 0;           // 0: never
  std::string group = "adapters";   // "adapters" (g, h) or "backbone" (f, when per task)
  double init_scale = 0.0;          // adapters: > 0 scaled-normal init, 0 fan-in uniform
  void Validate() const;
};

template <class V>
void VisitFields(ResetConfig& c, V& v) {
  v.Field("every_episodes", c.every_episodes, {.lo = 0, .hi = 1e9});
  v.Field("group", c.group, {.choices = {"adapters", "backbone"}});
  v.Field("init_scale", c.init_scale, {.lo = 0, .hi = 100});
}

// Re-initialises task `task`'s part of the group, zeroes its first and second Adam moments and
// restarts its Adam step count: a fresh optimiser for that task (with several tasks the Adam
// must hold per-task counts for the group, nn::Adam::SetTaskRanges, as rl::Td3 sets them).
void ResetTaskGroup(const ResetConfig& config, int task, Rng& rng, nn::ApbPolicy* policy,
                    nn::Adam* adam);

// Gives every task its own Adam step count in each group of `params` stacked over num_tasks
// (> 1), so that ResetTaskGroup can restart one task's optimiser.
void UsePerTaskAdamSteps(const nn::ParamSet& params, int num_tasks, nn::Adam* adam);

}  // namespace apb::rl
