// SAC's squashed Gaussian actor head (Haarnoja et al. 2018; PEARL's TanhGaussianPolicy): the
// actor network outputs [mean | log_std] (rows x 2 act_dim), log_std is clamped to [-20, 2]
// (nn/gaussian_head.h), u = mean + std * eps with eps from explicit Rng streams, a = tanh(u),
// and log pi(a|s) = sum_j [log N(u_j; mean_j, std_j^2) - log(1 - tanh(u_j)^2)], the correction
// computed stably as 2 (log 2 - u - softplus(-2u)) (Spinning Up's form; rlkit's
// log(1 - a^2 + 1e-6) differs only where tanh saturates).
// Backward runs through the reparameterised sample: given d_action and d_log_prob it returns the
// gradient at the network output, e.g. of the actor loss mean(alpha log pi(a|s) - Q(s, a)) with
// d_log_prob = alpha / rows and d_action = -dQ/da / rows. Per-row work runs in parallel over
// row blocks with no cross-row sums: the same bits on any thread count.
#pragma once

#include <cstdint>
#include <span>

#include "common/rng.h"
#include "nn/gaussian_head.h"
#include "nn/tensor.h"

namespace apb::nn {

// Caller-owned workspace, sized once for the largest row count.
struct TanhGaussianCache {
  int64_t capacity = 0;
  RowMatrix mean;      // (capacity x act_dim)
  RowMatrix log_std;   // (capacity x act_dim) clamped
  RowMatrix eps;       // (capacity x act_dim) the last Sample's noise; 0 after Mode
  RowMatrix action;    // (capacity x act_dim) tanh(mean + exp(log_std) * eps)
  RowMatrix log_prob;  // (capacity x 1) log pi(action | s), tanh correction included
};

// Extra loss terms on the pre-squash distribution, PEARL's policy regularisers (its weights
// 1e-3 on the means of mean^2 and log_std^2: mean_l2 = 1e-3 / (rows * act_dim)).
struct TanhGaussianRegularizer {
  float mean_l2 = 0.0f;     // adds mean_l2 * sum mean^2
  float log_std_l2 = 0.0f;  // adds log_std_l2 * sum log_std^2 (the clamped log_std)
};

class TanhGaussian {
 public:
  explicit TanhGaussian(int64_t act_dim, LogStdBounds bounds = {});

  TanhGaussianCache MakeCache(int64_t max_rows) const;

  // A sampled action for every row of out (rows x 2 act_dim): eps from `streams` by
  // SampleStandardNormal's rule (one per row, or per task with rows grouped by task).
  void Sample(ConstMatrixView out, std::span<Rng> streams, TanhGaussianCache& cache) const;
  // The deterministic action tanh(mean) (eps = 0) and its log-density.
  void Mode(ConstMatrixView out, TanhGaussianCache& cache) const;

  ConstMatrixView Action(const TanhGaussianCache& cache, int64_t rows) const;   // (rows x act_dim)
  ConstMatrixView LogProb(const TanhGaussianCache& cache, int64_t rows) const;  // (rows x 1)
  ConstMatrixView Mean(const TanhGaussianCache& cache, int64_t rows) const;     // (rows x act_dim)
  ConstMatrixView LogStd(const TanhGaussianCache& cache, int64_t rows) const;   // (rows x act_dim)

  // Gradient of sum_r [d_log_prob_r log pi_r + <d_action_r, a_r>] + regulariser w.r.t. out, with
  // eps held fixed, given the `out` of the last Sample/Mode. d_action (rows x act_dim) or
  // d_log_prob (rows x 1) with null data counts as zero. d_out (rows x 2 act_dim) is
  // OVERWRITTEN: it is the d_y of the actor network's Backward.
  void Backward(ConstMatrixView out, ConstMatrixView d_action, ConstMatrixView d_log_prob,
                const TanhGaussianRegularizer& reg, const TanhGaussianCache& cache,
                MatrixView d_out) const;

  int64_t act_dim() const { return act_dim_; }
  int64_t in_dim() const { return 2 * act_dim_; }  // the actor network's output width
  LogStdBounds bounds() const { return bounds_; }

 private:
  void Squash(ConstMatrixView out, int64_t rows, TanhGaussianCache& cache) const;
  void CheckRows(const char* what, ConstMatrixView out, const TanhGaussianCache& cache) const;

  int64_t act_dim_;
  LogStdBounds bounds_;
};

}  // namespace apb::nn
