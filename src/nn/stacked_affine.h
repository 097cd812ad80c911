// A per-task affine layer: the weights of num_tasks tasks in one (num_tasks x out_dim x in_dim)
// block of a ParamSet, input rows grouped by task (task k owns rows
// [k * rows_per_task, (k + 1) * rows_per_task)). Forward and backward are grouped GEMMs, one
// per task, run in parallel over tasks. num_tasks == 1 is the ordinary affine layer (its GEMM
// is then split over threads instead).
// Every Forward/Backward also has a functional form that reads the weights from `values` and
// writes their gradients to `grads`: flat vectors of params.size() floats laid out like the
// ParamSet's slab, which stays untouched (MAML evaluates θ' = θ - α∇L held in its own buffer).
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "common/rng.h"
#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::nn {

class StackedAffine {
 public:
  // Registers "<name>.weight" (num_tasks x out_dim x in_dim; (out_dim x in_dim) when
  // num_tasks == 1) and "<name>.bias" (num_tasks x out_dim) in `group` of `params`, which must
  // outlive the layer and not be allocated yet.
  StackedAffine(ParamSet& params, const std::string& name, int num_tasks, int64_t in_dim,
                int64_t out_dim, int group);

  // y (rows x out_dim) = x (rows x in_dim) W_k^T + b_k on the rows of each task k.
  void Forward(ConstMatrixView x, int64_t rows_per_task, MatrixView y) const;
  // The same for rows [r0, r0 + n) only, which all belong to task k; x and y hold all rows.
  // Safe to call for disjoint row ranges concurrently.
  void ForwardRows(int task, ConstMatrixView x, int64_t r0, int64_t n, MatrixView y,
                   Exec exec) const;

  // Backward given d_y (rows x out_dim). d_x (rows x in_dim; may be null) is overwritten; weight
  // gradients accumulate, scaled by `scale`, unless `param_grads` is false or the group is
  // frozen (then no weight-gradient work is done at all).
  void Backward(ConstMatrixView x, ConstMatrixView d_y, int64_t rows_per_task, float scale,
                bool param_grads, MatrixView* d_x);
  // The same for rows [r0, r0 + n) of task k. Concurrent calls for disjoint rows are safe
  // when they write no weight gradients (param_grads false) or belong to different tasks.
  void BackwardRows(int task, ConstMatrixView x, ConstMatrixView d_y, int64_t r0, int64_t n,
                    float scale, bool param_grads, MatrixView* d_x, Exec exec);

  // Functional forms (see the file comment). values and, when weight gradients are written,
  // grads must hold params.size() floats (apb::Error otherwise); grads may be empty when
  // param_grads is false or the group is frozen. Concurrent BackwardRows calls into different
  // grads vectors are safe whatever their tasks.
  void Forward(std::span<const float> values, ConstMatrixView x, int64_t rows_per_task,
               MatrixView y) const;
  void ForwardRows(std::span<const float> values, int task, ConstMatrixView x, int64_t r0,
                   int64_t n, MatrixView y, Exec exec) const;
  void Backward(std::span<const float> values, std::span<float> grads, ConstMatrixView x,
                ConstMatrixView d_y, int64_t rows_per_task, float scale, bool param_grads,
                MatrixView* d_x) const;
  void BackwardRows(std::span<const float> values, std::span<float> grads, int task,
                    ConstMatrixView x, ConstMatrixView d_y, int64_t r0, int64_t n, float scale,
                    bool param_grads, MatrixView* d_x, Exec exec) const;

  void InitFanInUniform(int task, Rng& rng);
  void InitScaledNormal(int task, float scale, Rng& rng);

  int num_tasks() const { return num_tasks_; }
  int64_t in_dim() const { return in_dim_; }
  int64_t out_dim() const { return out_dim_; }
  int group() const { return group_; }
  float* Weight(int task) { return params_->Value(weight_) + task * out_dim_ * in_dim_; }
  const float* Weight(int task) const {
    return params_->Value(weight_) + task * out_dim_ * in_dim_;
  }
  float* Bias(int task) { return params_->Value(bias_) + task * out_dim_; }
  const float* Bias(int task) const { return params_->Value(bias_) + task * out_dim_; }
  float* WeightGrad(int task) { return params_->Grad(weight_) + task * out_dim_ * in_dim_; }
  float* BiasGrad(int task) { return params_->Grad(bias_) + task * out_dim_; }
  ParamSet& params() { return *params_; }
  const ParamSet& params() const { return *params_; }
  // Whether Backward writes weight gradients: asked for and the group not frozen.
  bool WritesWeightGrads(bool param_grads) const { return param_grads && !params_->frozen(group_); }

 private:
  void CheckRows(const char* what, ConstMatrixView v, int64_t cols,
                 int64_t rows_per_task) const;
  void CheckSlab(const char* what, size_t size) const;
  // Task k's weight (out_dim x in_dim) and bias (out_dim) inside a slab-shaped vector.
  int64_t WeightOffset(int task) const {
    return params_->tensors()[weight_].offset + task * out_dim_ * in_dim_;
  }
  int64_t BiasOffset(int task) const { return params_->tensors()[bias_].offset + task * out_dim_; }

  ParamSet* params_;
  int num_tasks_;
  int64_t in_dim_, out_dim_;
  int group_;
  int weight_ = -1, bias_ = -1;
};

}  // namespace apb::nn
