// LayerNorm over the last dimension with a learned gain and bias (GPT-2's ln_1, ln_2, ln_f and
// Meta-DT's embed_ln): y = (x - mean) * rstd * gain + bias, rstd = 1 / sqrt(var + eps) with the
// biased variance, as torch.nn.LayerNorm and llm.c's layernorm_forward. The cache keeps each
// row's mean and rstd; backward recomputes the normalised row from x.
#pragma once

#include <cstdint>
#include <string>

#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::nn {

// Caller-owned per-row statistics of the last Forward, sized for the largest row count.
struct LayerNormCache {
  Eigen::VectorXf mean;  // (capacity)
  Eigen::VectorXf rstd;  // (capacity)
};

class LayerNorm {
 public:
  // Registers "<name>.weight" (dim) and "<name>.bias" (dim) in `group` of `params`.
  LayerNorm(ParamSet& params, const std::string& name, int64_t dim, int group,
            float eps = 1e-5f);

  LayerNormCache MakeCache(int64_t max_rows) const;
  // Gain 1, bias 0 (torch's default).
  void InitDefault();

  // y (rows x dim) from x (rows x dim); rows split over threads, each row's value independent
  // of the split. x must stay unchanged until the matching Backward.
  void Forward(ConstMatrixView x, MatrixView y, LayerNormCache& cache) const;
  // d_x (rows x dim) is OVERWRITTEN; gain and bias gradients ACCUMULATE (summed over rows in
  // row order, whatever the threads) unless the group is frozen. d_x may not alias d_y.
  void Backward(ConstMatrixView x, ConstMatrixView d_y, const LayerNormCache& cache,
                MatrixView d_x);

  int64_t dim() const { return dim_; }
  float* Weight() { return params_->Value(weight_); }
  float* Bias() { return params_->Value(bias_); }
  const float* Weight() const { return params_->Value(weight_); }
  const float* Bias() const { return params_->Value(bias_); }

 private:
  void CheckCache(int64_t rows, const LayerNormCache& cache) const;

  ParamSet* params_;
  int64_t dim_;
  int group_;
  float eps_;
  int weight_ = -1, bias_ = -1;
};

}  // namespace apb::nn
