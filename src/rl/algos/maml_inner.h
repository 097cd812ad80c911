// MAML's inner step and the chain rule through it (baselines.md §2.1, §3.3, §4.3), for one
// task: x' = x - α M ∇L_in(x), where M (a 0/1 mask over the slab) selects what the inner loop
// adapts: everything (MAML), the head (ANIL), the context φ (CAVIA). Its Jacobian is
// J = I - α M H with H = ∇²L_in(x), so
//   the meta-gradient of an outer loss at x' is Jᵀ u = u - α H (M u),
//   the Fisher product of TRPO through the step is Jᵀ F(x') J v,
// each costing one exact Hessian-vector product of the inner loss (rl/algos/maml_policy.h).
// Only M's blocks of ∇L_in and of H v are formed, and H (M u) skips M u's zero blocks: ANIL's
// and CAVIA's products cost less than MAML's. First order drops H (J = I).
#pragma once

#include <span>
#include <vector>

#include "rl/algos/maml_policy.h"

namespace apb::rl {

struct InnerStep {
  const MamlPolicy* policy = nullptr;
  std::span<const float> mask;  // M (P)
  float lr = 0.1f;              // α
  bool first_order = false;
};

// Per-thread scratch of the chain-rule products.
struct InnerScratch {
  MamlPolicyWorkspace ws;
  std::vector<float> a, b;  // (P)
};

// x_out = x - α M ∇L_in(x) on `train`; returns L_in(x).
double Adapt(const InnerStep& s, std::span<const float> x, const PgBatch& train,
             InnerScratch& scratch, std::span<float> x_out);
// out = Jᵀ u = u - α H(x) (M u) (first order: u). `at`: the policy's PG point at x on train
// (MamlPolicy::PreparePgPoint), shared by every product of an outer step.
void BackThroughInner(const InnerStep& s, const MamlPolicyPoint& at, std::span<const float> x,
                      const PgBatch& train, std::span<const float> u, InnerScratch& scratch,
                      std::span<float> out);
// out = J v = v - α M H(x) v (first order: v).
void ForwardThroughInner(const InnerStep& s, const MamlPolicyPoint& at, std::span<const float> x,
                         const PgBatch& train, std::span<const float> v, InnerScratch& scratch,
                         std::span<float> out);

}  // namespace apb::rl
