// Simulator throughput: the batched simulator against the raw single-environment mj_step loop
// on the same model (the physical limit), measured in the same process.
#pragma once

#include <string>

namespace apb::sim {

struct ThroughputResult {
  double env_steps_per_s = 0.0;  // environment steps (each frame_skip mj_steps) per second
  double mj_steps_per_s = 0.0;
  long env_steps = 0;
  double seconds = 0.0;
};

// Steps a BatchSim of `num_envs` environments (task parameters from the family's training
// sampler) with random actions for at least `seconds`, after a short warm-up. The actions are
// uniform in [-1, 1], or with action_std > 0 Gaussian N(0, action_std^2) clipped to [-1, 1]:
// what a fresh Gaussian policy sends. The distribution sets MuJoCo's cost through the states
// it drives the body into (cheetah: about 17% slower at std 0.1 than uniform;
// docs/benchmarks.md), so compare a learner's rollouts at its own.
ThroughputResult MeasureBatch(const std::string& family, int num_envs, int num_threads,
                              double seconds, uint64_t seed = 0, double action_std = 0.0);

// The same work with bare MuJoCo calls on one environment: write ctrl, frame_skip mj_steps,
// and a reset (mj_resetData + reset noise + mj_forward) when an episode ends; nothing else.
// With num_copies > 1, that many independent raw loops run at once on their own threads and
// their rates add up: the raw limit under the same load as a num_copies-thread batch.
ThroughputResult MeasureRawStep(const std::string& family, double seconds, uint64_t seed = 0,
                                int num_copies = 1, double action_std = 0.0);

// batched ÷ (threads × raw ÷ frame_skip): 1.0 means the batch adds no overhead to MuJoCo and
// scales perfectly over threads.
double BatchEfficiency(const ThroughputResult& batch, const ThroughputResult& raw,
                       int num_threads);

}  // namespace apb::sim
