// PPO's objective (Schulman et al. 2017) as VariBAD trains its policy with it (baselines.md §6;
// the reference's algorithms/ppo.py): the clipped surrogate, the clipped value loss with a Huber
// (smooth-L1) error, the entropy bonus, and the epochs x minibatches schedule over one rollout.
// The functions here are the per-row losses and their gradients; the learner owns the networks
// and runs the schedule (rl/algos/varibad.h).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "common/config_fields.h"
#include "common/rng.h"

namespace apb::rl {

struct PpoConfig {
  int epochs = 2;
  int minibatches = 8;
  double clip = 0.1;           // of the ratio and of the value change
  double value_coef = 0.5;
  double entropy_coef = 0.01;
  float learning_rate = 7e-4f;  // Adam, eps 1e-8
  float max_grad_norm = 0.5f;   // global, over policy and value
  double discount = 0.97;
  double gae_lambda = 0.9;
  bool huber_value_loss = true;
  bool clipped_value_loss = true;
};

template <class V>
void VisitFields(PpoConfig& c, V& v) {
  v.Field("epochs", c.epochs, {.lo = 1, .hi = 10000});
  v.Field("minibatches", c.minibatches, {.lo = 1, .hi = 1 << 20});
  v.Field("clip", c.clip, {.lo = 0, .hi = 10, .lo_open = true});
  v.Field("value_coef", c.value_coef, {.lo = 0, .hi = 1e6});
  v.Field("entropy_coef", c.entropy_coef, {.lo = 0, .hi = 1e6});
  v.Field("learning_rate", c.learning_rate, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("max_grad_norm", c.max_grad_norm, {.lo = 0, .hi = 1e6, .lo_open = true});
  v.Field("discount", c.discount, {.lo = 0, .hi = 1});
  v.Field("gae_lambda", c.gae_lambda, {.lo = 0, .hi = 1});
  v.Field("huber_value_loss", c.huber_value_loss, {});
  v.Field("clipped_value_loss", c.clipped_value_loss, {});
}

// Clipped surrogate over n rows: -mean_i min(ρ_i A_i, clip(ρ_i, 1 - ε, 1 + ε) A_i) with
// ρ = exp(log_prob - old_log_prob). d_log_prob (n) is OVERWRITTEN with the gradient w.r.t.
// log_prob: -ρ A / n where the unclipped term is the minimum, 0 where the clipped one is.
double PpoPolicyLoss(std::span<const float> log_prob, std::span<const float> old_log_prob,
                     std::span<const float> advantage, double clip, std::span<float> d_log_prob);

// Value loss over n rows: 0.5 mean_i max(e(v - R), e(v_old + clamp(v - v_old, -ε, ε) - R)) with
// e the Huber error (smooth-L1, β = 1) or the square; without clipping 0.5 mean e(v - R).
// d_value (n) is OVERWRITTEN with the gradient w.r.t. value.
double PpoValueLoss(std::span<const float> value, std::span<const float> old_value,
                    std::span<const float> ret, double clip, bool huber, bool clipped,
                    std::span<float> d_value);

// One epoch's minibatches: a uniform random permutation of [0, n) from rng (Fisher-Yates),
// cut into `minibatches` consecutive parts of n / minibatches rows (the remainder dropped, as
// torch's BatchSampler with drop_last). perm is resized to n.
void PpoPermutation(int64_t n, Rng& rng, std::vector<int64_t>& perm);

}  // namespace apb::rl
