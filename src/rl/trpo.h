// The trust-region step of TRPO (Schulman et al. 2015) as MAML-TRPO's outer loop uses it
// (pytorch-maml-rl maml_rl/metalearners/maml_trpo.py step(), maml_rl/utils/optimization.py;
// baselines.md §2.1): conjugate gradient on the damped Fisher product for the direction s of
// the loss gradient g, the step s·√(2δ / sᵀ(F + d I)s), and a backtracking line search that
// accepts the first try whose loss is below the old loss and whose KL is below δ, or else
// restores the parameters. The products and the evaluation are callbacks, so the same code
// serves any parameterisation (MAML's θ, evaluated through the inner step).
#pragma once

#include <functional>
#include <span>

#include "common/config_fields.h"

namespace apb::rl {

struct TrpoConfig {
  double max_kl = 0.01;
  int cg_iterations = 10;
  double cg_damping = 1e-5;
  double cg_residual_tol = 1e-10;
  double backtrack_ratio = 0.8;
  int line_search_steps = 15;
};

template <class V>
void VisitFields(TrpoConfig& c, V& v) {
  v.Field("max_kl", c.max_kl, {.lo = 0, .hi = 10, .lo_open = true});
  v.Field("cg_iterations", c.cg_iterations, {.lo = 1, .hi = 1000});
  v.Field("cg_damping", c.cg_damping, {.lo = 0, .hi = 10});
  v.Field("cg_residual_tol", c.cg_residual_tol, {.lo = 0, .hi = 1});
  v.Field("backtrack_ratio", c.backtrack_ratio, {.lo = 0, .hi = 1, .lo_open = true});
  v.Field("line_search_steps", c.line_search_steps, {.lo = 1, .hi = 1000});
}

// out = A v, A symmetric positive definite.
using LinearOperator = std::function<void(std::span<const float> v, std::span<float> out)>;

// x ≈ A⁻¹ b after at most `iterations` CG iterations from x = 0, stopping early once the
// squared residual is below residual_tol. Returns the iterations done.
int ConjugateGradient(const LinearOperator& a, std::span<const float> b, int iterations,
                      double residual_tol, std::span<float> x);

struct LossAndKl {
  double loss = 0.0, kl = 0.0;
};

struct TrpoResult {
  double loss_before = 0.0, loss = 0.0, kl = 0.0;  // loss and KL at the final parameters
  int tries = 0;                                   // line-search evaluations
  bool accepted = false;                           // false: the parameters were restored
  int cg_iterations = 0;
};

// One TRPO step on theta given the loss gradient there and its loss. fisher: the Fisher
// product without damping (added here); evaluate: loss and KL to the old policy at the
// parameters passed.
TrpoResult TrpoStep(const TrpoConfig& config, std::span<float> theta, std::span<const float> grad,
                    double loss_before, const LinearOperator& fisher,
                    const std::function<LossAndKl(std::span<const float>)>& evaluate);

}  // namespace apb::rl
