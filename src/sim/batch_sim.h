// BatchSim: N environments of one task family stepped in lockstep, in parallel with oneTBB.
// Each environment writes its row of the batch buffers in place; nothing is allocated per step.
// Results are bit-identical for any thread count: each environment owns its RNG stream
// (seed, env index) and no step reads another environment's state.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <oneapi/tbb/task_arena.h>

#include "common/rng.h"
#include "sim/model.h"
#include "sim/task_family.h"

namespace apb::sim {

// Everything a BatchSim's future depends on, for checkpoints. Per environment its MuJoCo state
// field by field (batch_sim_state.cc: besides qpos and qvel the solver warm start and the
// positions of the last substep that rewards read, so a restored run continues
// bit-identically), its RNG, the episode counters and the current observation row.
struct BatchSimState {
  int64_t data_bytes = 0;               // per environment
  std::vector<uint8_t> data;            // (num_envs x data_bytes)
  std::vector<uint64_t> rng;            // (num_envs x 4)
  std::vector<int32_t> episode_steps;   // (num_envs)
  std::vector<double> episode_sum;      // (num_envs)
  std::vector<float> obs;               // (num_envs x obs_dim)
  std::vector<int64_t> instability_resets;  // (num_envs)
};

struct BatchSimConfig {
  std::string family;          // a registered family name (sim/registry.h)
  std::vector<double> params;  // one task parameter per environment; size = num_envs
  uint64_t seed = 0;           // environment i draws from Rng(seed, first_env + i)
  // The global index of environment 0 when a run's environments are split over processes
  // (dist/communicator.h): each environment draws the same stream wherever it runs.
  uint64_t first_env = 0;
  int num_threads = 0;         // 0: oneTBB's default (all hardware threads)
  SimOptions options;
  std::string model_path;      // empty: data/models/<family's model>.xml

  // Throws apb::Error naming the bad field.
  void Validate() const;
};

class BatchSim {
 public:
  explicit BatchSim(const BatchSimConfig& config);
  ~BatchSim();
  BatchSim(const BatchSim&) = delete;
  BatchSim& operator=(const BatchSim&) = delete;

  int num_envs() const { return num_envs_; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  int horizon() const { return horizon_; }
  const TaskFamily& family() const { return *family_; }
  const BatchSimConfig& config() const { return config_; }

  // Starts a new episode in every environment and fills obs().
  void Reset();

  // New task parameters, one per environment, without rebuilding the batch (meta-RL draws
  // fresh tasks every meta-iteration); then Reset(). Families that change dynamics keep one
  // model per distinct parameter, built here on the calling thread; models no longer used are
  // released. Throws apb::Error, changing nothing, for a bad count or parameter.
  void SetParams(std::span<const double> params);

  // Applies one action row per environment (clipped to the control range), runs frame_skip
  // substeps in each, and fills the outputs below. Environments whose episode ended
  // (terminated or truncated) are reset at once: their final observation goes to final_obs()
  // and obs() holds the first observation of the next episode.
  // actions: (rows x cols) row-major, rows = num_envs, cols = act_dim, all finite.
  void Step(std::span<const float> actions, int rows, int cols);

  std::span<const float> obs() const { return obs_; }              // (num_envs x obs_dim)
  std::span<const float> rewards() const { return reward_; }       // (num_envs)
  std::span<const uint8_t> terminated() const { return terminated_; }  // (num_envs)
  std::span<const uint8_t> truncated() const { return truncated_; }    // (num_envs)
  std::span<const float> final_obs() const { return final_obs_; }  // (num_envs x obs_dim), rows valid where an episode ended
  std::span<const double> episode_return() const { return ended_return_; }  // (num_envs), valid where an episode ended
  std::span<const int> episode_length() const { return ended_length_; }     // (num_envs), valid where an episode ended
  // (num_envs) the undiscounted return of each environment's current episode so far
  std::span<const double> current_return() const { return episode_sum_; }

  // Numerical blow-ups (MuJoCo bad qpos/qvel/qacc, contact or constraint buffer overflow, or a
  // non-finite observation) per environment since construction. Such an episode is ended as truncated, with reward 0 and
  // its last good observation as final observation, and the environment is reset.
  std::span<const int64_t> instability_resets() const { return instability_resets_; }
  int64_t total_instability_resets() const;

  double param(int env) const { return params_[env]; }
  const mjModel& model(int env) const { return *env_model_[env]; }
  const mjData& data(int env) const { return *data_[env]; }
  // Checkpoint support: the state after the last Step or Reset, and its restoration into a
  // BatchSim built from the same config (sizes are checked; a mismatch throws and changes
  // nothing).
  BatchSimState SaveState() const;
  void RestoreState(const BatchSimState& state);

  // Mutable access for tests that construct a state by hand; call Reobserve afterwards.
  mjData& mutable_data(int env) { return *data_[env]; }
  // Recomputes derived quantities (mj_forward) and the observation row of `env`.
  void Reobserve(int env);

 private:
  void AssignModels();
  void StepEnv(int env, std::span<const float> actions);
  void EndEpisode(int env, double reward, bool term, bool trunc);
  void ResetEnv(int env);
  void Observe(int env, float* out) const;

  BatchSimConfig config_;
  const TaskFamily* family_;
  int num_envs_, obs_dim_, act_dim_, horizon_, frame_skip_;
  std::vector<double> params_;               // (num_envs)
  ModelPtr nominal_;                         // the family's model as loaded
  std::map<double, ModelPtr> task_models_;   // one copy per distinct parameter, if dynamics change
  std::vector<const mjModel*> env_model_;    // (num_envs) model each environment runs
  std::vector<DataPtr> data_;                // (num_envs)
  std::vector<Rng> rng_;                     // (num_envs)
  std::vector<int32_t> episode_steps_;       // (num_envs)
  std::vector<double> episode_sum_;          // (num_envs)
  std::vector<double> ctrl_;                 // (num_envs x act_dim) clipped actions in double
  std::vector<float> obs_, final_obs_;       // (num_envs x obs_dim)
  std::vector<float> reward_;                // (num_envs)
  std::vector<uint8_t> terminated_, truncated_;  // (num_envs)
  std::vector<double> ended_return_;         // (num_envs)
  std::vector<int> ended_length_;            // (num_envs)
  std::vector<int64_t> instability_resets_;  // (num_envs)
  bool compute_contact_forces_;
  std::unique_ptr<tbb::task_arena> arena_;
};

}  // namespace apb::sim
