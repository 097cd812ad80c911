#include "rl/sim_state_file.h"

#include "rl/checkpoint_io.h"

namespace apb::rl {

void WriteSimState(h5::File& f, const std::string& g, const sim::BatchSimState& s,
                   bool envs_are_learners) {
  const hsize_t n = s.episode_steps.size();
  WriteVector(f, g + "/data", s.data, {n, static_cast<hsize_t>(s.data_bytes)});
  WriteVector(f, g + "/rng", s.rng, {n, 4});
  WriteVector(f, g + "/episode_steps", s.episode_steps);
  WriteVector(f, g + "/episode_sum", s.episode_sum);
  WriteVector(f, g + "/obs", s.obs, {n, s.obs.size() / n});
  WriteVector(f, g + "/instability_resets", s.instability_resets);
  for (const char* name : {"data", "rng", "episode_steps", "episode_sum", "obs",
                           "instability_resets"}) {
    if (envs_are_learners) {
      storage::MarkLearnerRows(f, g + "/" + name);
    } else {
      storage::MarkRankZero(f, g + "/" + name);
    }
  }
}

sim::BatchSimState ReadSimState(const h5::File& f, const std::string& g,
                                const sim::BatchSim& into) {
  const hsize_t n = into.num_envs();
  sim::BatchSimState s;
  h5::Shape data_shape;
  s.data = f.ReadAll<uint8_t>(g + "/data", &data_shape);  // checks the storage before allocating
  if (data_shape.size() != 2 || data_shape[0] != n)
    f.Fail(g + "/data", "shape " + h5::ShapeString(data_shape) + ", expected " +
                            std::to_string(n) + " environments");
  s.data_bytes = static_cast<int64_t>(data_shape[1]);
  s.rng = ReadVector<uint64_t>(f, g + "/rng", {n, 4});
  s.episode_steps = ReadVector<int32_t>(f, g + "/episode_steps", {n});
  s.episode_sum = ReadVector<double>(f, g + "/episode_sum", {n});
  s.obs = ReadVector<float>(f, g + "/obs", {n, static_cast<hsize_t>(into.obs_dim())});
  s.instability_resets = ReadVector<int64_t>(f, g + "/instability_resets", {n});
  return s;
}

}  // namespace apb::rl
