// Parameter-space exploration noise (Plappert et al. 2017, apb.md §4): at each episode start,
// the acting copy of task k's policy becomes its learning copy plus N(0, σ_k²) on every
// parameter of one group (the adapters g, h by default). σ is fixed, or adapted every
// `adapt_every` updates: with d = RMS over a batch of |π_perturbed(s) - π(s)|, σ ← σ / 1.01 if
// d > δ, else σ · 1.01. The learning copy is never touched.
#pragma once

#include <string>
#include <vector>

#include "common/config_fields.h"
#include "common/rng.h"
#include "nn/apb_policy.h"
#include "rl/task_slices.h"

namespace apb::rl {

struct ParamNoiseConfig {
  double sigma = 0.005;               // initial σ (apb.md §5 lists one per family)
  std::string group = "adapters";     // which parameters are perturbed
  bool adaptive = false;              // Plappert's rule
  double target_distance = 0.1;       // δ of the rule, in action units
  double adapt_factor = 1.01;
  int adapt_every = 50;               // updates between adaptations
  void Validate() const;
};

template <class V>
void VisitFields(ParamNoiseConfig& c, V& v) {
  v.Field("sigma", c.sigma, {.lo = 0, .hi = 100});
  v.Field("group", c.group, {.choices = {"adapters", "backbone"}});
  v.Field("adaptive", c.adaptive, {});
  v.Field("target_distance", c.target_distance, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("adapt_factor", c.adapt_factor, {.lo = 1, .hi = 10, .lo_open = true});
  v.Field("adapt_every", c.adapt_every, {.lo = 1, .hi = 1e9});
}

class ParamNoise {
 public:
  ParamNoise(const ParamNoiseConfig& config, const nn::ApbPolicy& policy);

  // acting[task] := learning[task] + noise on the group (other groups copied unchanged).
  void Perturb(int task, const nn::ApbPolicy& learning, Rng& rng, nn::ApbPolicy* acting) const;

  // Plappert's rule for every task from the actions of both copies on the same states.
  // actions: (num_tasks*rows_per_task x act_dim) each, rows grouped by task.
  void Adapt(nn::ConstMatrixView clean, nn::ConstMatrixView perturbed, int64_t rows_per_task);

  double sigma(int task) const { return sigma_[task]; }
  void set_sigma(int task, double s) { sigma_[task] = s; }
  const ParamNoiseConfig& config() const { return config_; }
  int group() const { return group_; }

 private:
  ParamNoiseConfig config_;
  int group_, num_tasks_;
  std::vector<double> sigma_;  // (num_tasks)
};

}  // namespace apb::rl
