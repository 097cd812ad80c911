// A task family: one robot model, one observation/reward/termination rule, and a scalar task
// parameter (target velocity, direction, goal angle or rand-params exponent α) per environment.
// Families are stateless; all per-environment state lives in mjData and in the batch.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <mujoco/mujoco.h>

#include "common/rng.h"

namespace apb::sim {

// Options that change how a family builds its tasks (all off/default = the APB paper setup).
struct SimOptions {
  // Compute cfrc_ext with mj_rnePostConstraint (ant contact cost and ant-goal observation).
  // Off by default: the reference runs had these terms at zero (tasks.md §4).
  bool contact_forces = false;
  // Episodes always run to the horizon: the family's termination rule is ignored (several
  // meta-RL baselines assume fixed-length episodes; baselines.md §10).
  bool never_terminate = false;
  // Rand-params scheme. kScalar: one α per task scales every mass, inertia (1.5^α) and
  // damping (1.3^α). kPerElement: the older rand_param_envs scheme, each element its own
  // exponent ~ U(-limit, limit), friction included, drawn from a stream keyed by the task
  // parameter (which then acts as a task id).
  enum class RandScheme { kScalar, kPerElement };
  RandScheme rand_scheme = RandScheme::kScalar;
  double per_element_limit = 3.0;
};

// Quantities remembered from just before the frame-skip substeps (for finite differences).
struct PreStep {
  double x = 0.0;  // root x position
  double y = 0.0;  // root y position (ant)
};

struct ParamDomain {
  std::string name;  // what the parameter means, e.g. "target velocity"
  double lo = 0.0;   // inclusive bounds
  double hi = 0.0;
  bool discrete_sign = false;  // only -1 or +1 allowed (cheetah-dir)
};

class TaskFamily {
 public:
  virtual ~TaskFamily() = default;

  virtual std::string Name() const = 0;
  virtual std::string ModelName() const = 0;  // data/models/<name>.xml
  virtual int FrameSkip() const = 0;
  virtual int Horizon() const { return 200; }  // truncation length in env steps
  virtual int ObsDim(const mjModel& m) const = 0;
  // Family whose tasks the APB experiment meta-trains on (cheetah-dir meta-trains on cheetah-vel).
  virtual std::string MetaTrainFamily() const { return Name(); }

  // ---- task parameters ----
  virtual ParamDomain Domain() const = 0;
  // Throws apb::Error naming the family and the bad value.
  void ValidateParam(double param) const;
  // n draws from the APB meta-training distribution (apb.md §6).
  virtual std::vector<double> SampleTrainParams(int n, Rng& rng) const = 0;
  // The out-of-distribution test value(s) of apb.md §6.
  virtual std::vector<double> OodParams() const = 0;

  // ---- dynamics ----
  // Whether ApplyParam changes the model (then each task gets its own model copy).
  virtual bool ChangesDynamics() const { return false; }
  // Writes the task's physics into `m`, a copy of `nominal`.
  virtual void ApplyParam(double param, const SimOptions& options, const mjModel& nominal,
                          mjModel* m) const {}

  // ---- per-environment hooks ----
  // qpos/qvel of the episode start (mj_resetData has run; mj_forward runs afterwards).
  virtual void ResetState(const mjModel& m, Rng& rng, mjData* d) const = 0;
  virtual PreStep BeforeStep(const mjModel& m, const mjData& d) const;
  // `action` is already clipped to the control range; dt = timestep * frame_skip.
  virtual double Reward(const mjModel& m, const mjData& d, const PreStep& before,
                        std::span<const double> action, double param, double dt) const = 0;
  virtual bool Terminated(const mjModel& m, const mjData& d) const { return false; }
  virtual void Observe(const mjModel& m, const mjData& d, std::span<float> obs) const = 0;
  // Whether the family reads cfrc_ext (then contact_forces computes it).
  virtual bool UsesContactForces() const { return false; }
};

}  // namespace apb::sim
