// A state-independent log-std: one learned vector per task, (num_tasks x dim), in a ParamSet
// group of its own, so an optimiser or an inner loop includes or masks it by group (ANIL adapts
// it with the head; a trust region treats its Fisher block, 2 I, apart from the mean's).
// The policies of MAML/ANIL/CAVIA (pytorch-maml-rl initialises std 1) and of VariBAD's PPO.
// Its views plug into nn/diag_gaussian.h as a DiagGaussian's log_std (rows grouped by task, or
// one vector for all rows when num_tasks == 1).
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::nn {

class LogStdParam {
 public:
  // Registers group "<name>" and in it tensor "<name>" ((num_tasks x dim); (dim) for one task)
  // in `params`, which must outlive this and not be allocated yet.
  LogStdParam(ParamSet& params, const std::string& name, int num_tasks, int64_t dim);

  // Every task's log-std = log(std); std must be positive.
  void Init(float std);

  ConstMatrixView Values() const;  // (num_tasks x dim), the stored values
  MatrixView MutableValues();
  // (num_tasks x dim) inside a slab-shaped vector of params.size() floats (MAML's θ').
  ConstMatrixView Values(std::span<const float> values) const;
  // (num_tasks x dim) gradient view into params.grads(), or a null view while the group is
  // frozen, which the Gaussian backward functions then skip (no gradient work when frozen).
  MatrixView Grads();
  // The same inside a caller's slab-shaped gradient vector.
  MatrixView Grads(std::span<float> grads) const;

  int group() const { return group_; }
  int tensor() const { return tensor_; }
  int num_tasks() const { return num_tasks_; }
  int64_t dim() const { return dim_; }

 private:
  void CheckSlab(const char* what, size_t size) const;
  int64_t Offset() const { return params_->tensors()[tensor_].offset; }

  ParamSet* params_;
  int num_tasks_;
  int64_t dim_;
  int group_, tensor_;
};

}  // namespace apb::nn
