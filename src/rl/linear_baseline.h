// The linear feature baseline of MAML-TRPO (rllab's LinearFeatureBaseline, pytorch-maml-rl
// maml_rl/baseline.py; baselines.md §2.2): V(s, t) = wᵀ φ(s, t) with
// φ = [s, s², t/100, (t/100)², (t/100)³, 1] (2·obs_dim + 4 features, t the step within the
// episode), fitted to one task's discounted returns by a ridge solve of the normal equations,
// (XᵀX + c I) w = Xᵀy, in double. The retry rule: when the solve fails or gives a non-finite
// coefficient, c is multiplied by 10, at most 5 tries; then apb::Error.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "nn/tensor.h"

namespace apb::rl {

class LinearBaseline {
 public:
  explicit LinearBaseline(int obs_dim, double reg = 1e-5);

  int num_features() const { return 2 * obs_dim_ + 4; }
  // The features of one row into out (num_features()).
  void Features(const float* obs, int64_t t, double* out) const;
  // Fits on the rows obs (n x obs_dim) at steps t (n) to targets (n).
  void Fit(nn::ConstMatrixView obs, std::span<const int64_t> t, std::span<const float> targets);
  // out (n) = V(obs_r, t_r).
  void Predict(nn::ConstMatrixView obs, std::span<const int64_t> t, std::span<float> out) const;

  const std::vector<double>& coeffs() const { return coeffs_; }
  double reg_used() const { return reg_used_; }  // the ridge of the last successful fit

 private:
  int obs_dim_;
  double reg_;
  double reg_used_ = 0.0;
  std::vector<double> coeffs_;  // (num_features), zero before the first fit
};

}  // namespace apb::rl
