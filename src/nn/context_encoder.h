// PEARL's probabilistic context encoder (Rakelly et al. 2019 §4; oyster's agent.py): an MLP maps
// every context transition c_n = (s, a, r[, s']) to a Gaussian factor N(mean_n, var_n), its
// output [mean | pre-variance] with var_n = max(softplus(pre), 1e-7); the factors of one task
// multiply into the posterior q(z | c) (nn/product_of_gaussians.h), and z = mean + sqrt(var) eps
// is reparameterised. The encoder's loss is kl_weight * sum_k KL(q(z | c_k) ‖ N(0, I))
// (nn/gaussian_kl.h) plus whatever the caller's losses put on z: Backward takes d_z, in PEARL
// the critic loss's gradient with respect to its z inputs, summed over each task's rows.
// All tasks' transitions run through the MLP as one stacked batch.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"
#include "nn/mlp.h"
#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::nn {

struct ContextEncoderConfig {
  int64_t in_dim = 0;                             // transition width: s, a, r (and s')
  std::vector<int64_t> hidden = {200, 200, 200};  // oyster: 3 x 200 ReLU
  int64_t latent = 5;
};

inline constexpr float kMinFactorVar = 1e-7f;  // oyster's clamp of every factor's variance

// Caller-owned workspace, sized once for the largest context (rows) and task count.
struct ContextEncoderCache {
  int64_t capacity = 0, max_tasks = 0, tasks = 0;
  std::vector<int64_t> offsets;  // (tasks + 1) the last Infer's task row ranges
  MlpCache mlp;
  RowMatrix factor_mean, factor_var;      // (capacity x latent)
  RowMatrix d_factor_mean, d_factor_var;  // (capacity x latent)
  RowMatrix d_out;                        // (capacity x 2 latent) gradient at the MLP output
  RowMatrix mean, var, log_std;           // (max_tasks x latent) q(z | c) of every task
  RowMatrix eps, z;                       // (max_tasks x latent) the last Sample
  RowMatrix kl, d_kl;                     // (max_tasks x 1) KL(q ‖ N(0, I)), its weight
  RowMatrix d_mean, d_log_std, d_var;     // (max_tasks x latent)
};

class ContextEncoder {
 public:
  // Registers the MLP "<name>.<l>.weight/bias" in `group` of `params` (one network, shared by
  // all tasks).
  ContextEncoder(ParamSet& params, const std::string& name, const ContextEncoderConfig& config,
                 int group);

  ContextEncoderCache MakeCache(int64_t max_rows, int64_t max_tasks) const;

  // q(z | c_k) of every task k from its rows [offsets[k], offsets[k+1]) of context
  // (rows x in_dim), and its KL to N(0, I). context must stay unchanged until Backward.
  void Infer(ConstMatrixView context, std::span<const int64_t> offsets,
             ContextEncoderCache& cache) const;
  // z of every task after Infer; eps from `streams` (one per task, or one for all).
  void SampleZ(std::span<Rng> streams, ContextEncoderCache& cache) const;

  // (tasks x latent) views of the last Infer / SampleZ; Kl is (tasks x 1).
  ConstMatrixView Mean(const ContextEncoderCache& c) const { return TopRows(c.mean, c.tasks); }
  ConstMatrixView Var(const ContextEncoderCache& c) const { return TopRows(c.var, c.tasks); }
  ConstMatrixView Z(const ContextEncoderCache& c) const { return TopRows(c.z, c.tasks); }
  ConstMatrixView Kl(const ContextEncoderCache& c) const { return TopRows(c.kl, c.tasks); }
  // The sum over tasks of the KL terms (oyster sums them, it does not average).
  double KlSum(const ContextEncoderCache& c) const;

  // Accumulates into the weight gradients the gradient of kl_weight * sum_k KL_k + sum_k
  // <d_z_k, z_k> (d_z: tasks x latent, the last SampleZ's eps held fixed; null data: KL only).
  void Backward(ConstMatrixView context, ConstMatrixView d_z, float kl_weight,
                ContextEncoderCache& cache);
  // The same gradient task by task, each task's own GEMMs over its own rows: task k's into
  // parts[k * stride, k * stride + params().size()) (overwritten, the slab layout), for a sum
  // over a fixed tree whose bits do not depend on where the tasks are (PEARL over MPI ranks).
  // The stored gradients are not touched.
  void BackwardByTask(ConstMatrixView context, ConstMatrixView d_z, float kl_weight,
                      ContextEncoderCache& cache, float* parts, int64_t stride);

  void InitFanInUniform(Rng& rng) { mlp_.InitFanInUniform(0, rng); }
  const ContextEncoderConfig& config() const { return config_; }
  Mlp& mlp() { return mlp_; }
  const Mlp& mlp() const { return mlp_; }

 private:
  // c.d_out, the loss's gradient at the MLP's output, from d_z and the KL.
  void OutputGradient(ConstMatrixView d_z, float kl_weight, ContextEncoderCache& c) const;

  ContextEncoderConfig config_;
  Mlp mlp_;
};

}  // namespace apb::nn
