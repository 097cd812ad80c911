// A sample of the states each task's replay buffer holds at the end of a run
// (DIR/replay_states.h5): the inputs of the Theorem 2 coverage report. Layout: dataset
// "states" float32 (num_tasks x per_task x obs_dim), written through a temporary file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace apb::storage {

struct StateSample {
  int64_t num_tasks = 0, per_task = 0, obs_dim = 0;
  std::vector<float> states;  // (num_tasks x per_task x obs_dim)
  const float* Row(int64_t task, int64_t i) const {
    return states.data() + (task * per_task + i) * obs_dim;
  }
};

void WriteStateSample(const std::string& path, const StateSample& sample);
// Throws apb::Error naming the file if it is missing, "states" is not 3-dimensional or
// holds a non-finite value (the distances of the coverage report would be NaN).
StateSample ReadStateSample(const std::string& path);

}  // namespace apb::storage
