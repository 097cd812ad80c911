// Returns and advantages of on-policy rollouts (rl/rollout_store.h), with episode boundaries:
// a termination cuts the bootstrap (the state has no future), a truncation bootstraps from the
// value of the final observation (time ran out, the state had a future), and no sum crosses
// from one episode into the next. All arrays are time-major, row t * num_envs + e.
// Used by the policy-gradient baselines (MAML/ANIL/CAVIA: reward-to-go, GAE with λ = 1) and
// PPO (VariBAD: GAE).
#pragma once

#include <cstdint>
#include <span>

namespace apb::rl {

struct RolloutShape {
  int64_t steps = 0;  // T
  int num_envs = 0;   // n
  int64_t rows() const { return steps * num_envs; }
};

// returns[t,e] = Σ_k γ^k r[t+k,e] to the end of the episode, plus γ^(K) next_value at the row
// where the sum stops for a truncation or the rollout's end (K rows later), unless
// next_value is empty (no bootstrap: the sum stops there). All spans are (T*n).
void DiscountedReturns(const RolloutShape& shape, std::span<const float> reward,
                       std::span<const uint8_t> terminated, std::span<const uint8_t> truncated,
                       std::span<const float> next_value, double gamma, std::span<float> returns);

// Generalised advantage estimation (Schulman et al. 2016):
//   δ[t] = r[t] + γ (1 - terminated[t]) next_value[t] - value[t]
//   A[t] = δ[t] + γ λ (1 - done[t]) A[t+1],   done = terminated or truncated
// where next_value[t] is the value of row t's next observation (the final one where an
// episode ended). returns = A + value (the value target). All spans are (T*n).
void Gae(const RolloutShape& shape, std::span<const float> reward, std::span<const float> value,
         std::span<const float> next_value, std::span<const uint8_t> terminated,
         std::span<const uint8_t> truncated, double gamma, double lambda,
         std::span<float> advantages, std::span<float> returns);

// x := (x - mean) / (std + eps) over all rows (population std, double sums in row order).
void NormalizeInPlace(std::span<float> x, double eps = 1e-8);

}  // namespace apb::rl
