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

// Re-initialises task `task`'s part of the group and zeroes its first and second Adam moments.
// With one task the group's Adam step count restarts too (a fresh optimiser); with several
// tasks the shared count is kept, since the other tasks keep training.
void ResetTaskGroup(const ResetConfig& config, int task, Rng& rng, nn::ApbPolicy* policy,
                    nn::Adam* adam);

}  // namespace apb::rl
