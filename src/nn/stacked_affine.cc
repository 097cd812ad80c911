#include "nn/stacked_affine.h"

#include <tbb/parallel_for.h>

#include "nn/affine.h"
#include "nn/init.h"

namespace apb::nn {

StackedAffine::StackedAffine(ParamSet& params, const std::string& name, int num_tasks,
                             int64_t in_dim, int64_t out_dim, int group)
    : params_(&params), num_tasks_(num_tasks), in_dim_(in_dim), out_dim_(out_dim),
      group_(group) {
  if (num_tasks <= 0 || in_dim <= 0 || out_dim <= 0) {
    throw Error("nn: layer '" + name + "' needs positive num_tasks, in_dim, out_dim");
  }
  if (num_tasks == 1) {
    weight_ = params.AddTensor(name + ".weight", {out_dim, in_dim}, group);
    bias_ = params.AddTensor(name + ".bias", {out_dim}, group);
  } else {
    weight_ = params.AddTensor(name + ".weight", {num_tasks, out_dim, in_dim}, group);
    bias_ = params.AddTensor(name + ".bias", {num_tasks, out_dim}, group);
  }
}

void StackedAffine::CheckRows(const char* what, ConstMatrixView v, int64_t cols,
                              int64_t rows_per_task) const {
  CheckShape(what, v, num_tasks_ * rows_per_task, cols);
}

void StackedAffine::CheckSlab(const char* what, size_t size) const {
  if (static_cast<int64_t>(size) != params_->size()) {
    throw Error("nn: layer '" + params_->tensors()[weight_].name + "' " + what + " has " +
                std::to_string(size) + " floats, its ParamSet slab " +
                std::to_string(params_->size()));
  }
}

// ---- at the ParamSet's own slab ----

void StackedAffine::ForwardRows(int task, ConstMatrixView x, int64_t r0, int64_t n,
                                MatrixView y, Exec exec) const {
  ForwardRows(params_->values(), task, x, r0, n, y, exec);
}

void StackedAffine::Forward(ConstMatrixView x, int64_t rows_per_task, MatrixView y) const {
  Forward(params_->values(), x, rows_per_task, y);
}

void StackedAffine::BackwardRows(int task, ConstMatrixView x, ConstMatrixView d_y, int64_t r0,
                                 int64_t n, float scale, bool param_grads, MatrixView* d_x,
                                 Exec exec) {
  BackwardRows(params_->values(), params_->grads(), task, x, d_y, r0, n, scale, param_grads, d_x,
               exec);
}

void StackedAffine::Backward(ConstMatrixView x, ConstMatrixView d_y, int64_t rows_per_task,
                             float scale, bool param_grads, MatrixView* d_x) {
  Backward(params_->values(), params_->grads(), x, d_y, rows_per_task, scale, param_grads, d_x);
}

// ---- at caller-owned slab-shaped vectors ----

void StackedAffine::ForwardRows(std::span<const float> values, int task, ConstMatrixView x,
                                int64_t r0, int64_t n, MatrixView y, Exec exec) const {
  CheckSlab("values", values.size());
  AffineForward(n, in_dim_, out_dim_, x.Row(r0), values.data() + WeightOffset(task),
                values.data() + BiasOffset(task), y.Row(r0), exec);
}

void StackedAffine::Forward(std::span<const float> values, ConstMatrixView x, int64_t rows_per_task,
                            MatrixView y) const {
  CheckRows("StackedAffine x", x, in_dim_, rows_per_task);
  CheckRows("StackedAffine y", y, out_dim_, rows_per_task);
  CheckSlab("values", values.size());
  if (num_tasks_ == 1) return ForwardRows(values, 0, x, 0, rows_per_task, y, Exec::kParallel);
  tbb::parallel_for(0, num_tasks_, [&](int k) {
    ForwardRows(values, k, x, k * rows_per_task, rows_per_task, y, Exec::kSerial);
  });
}

void StackedAffine::BackwardRows(std::span<const float> values, std::span<float> grads, int task,
                                 ConstMatrixView x, ConstMatrixView d_y, int64_t r0, int64_t n,
                                 float scale, bool param_grads, MatrixView* d_x, Exec exec) const {
  CheckSlab("values", values.size());
  const bool weights = WritesWeightGrads(param_grads);
  if (weights) CheckSlab("grads", grads.size());
  AffineBackward(n, in_dim_, out_dim_, x.Row(r0), values.data() + WeightOffset(task), d_y.Row(r0),
                 scale, d_x != nullptr ? d_x->Row(r0) : nullptr,
                 weights ? grads.data() + WeightOffset(task) : nullptr,
                 weights ? grads.data() + BiasOffset(task) : nullptr, exec);
}

void StackedAffine::Backward(std::span<const float> values, std::span<float> grads,
                             ConstMatrixView x, ConstMatrixView d_y, int64_t rows_per_task,
                             float scale, bool param_grads, MatrixView* d_x) const {
  CheckRows("StackedAffine x", x, in_dim_, rows_per_task);
  CheckRows("StackedAffine d_y", d_y, out_dim_, rows_per_task);
  if (d_x != nullptr) CheckRows("StackedAffine d_x", *d_x, in_dim_, rows_per_task);
  CheckSlab("values", values.size());
  if (WritesWeightGrads(param_grads)) CheckSlab("grads", grads.size());
  if (num_tasks_ == 1) {
    return BackwardRows(values, grads, 0, x, d_y, 0, rows_per_task, scale, param_grads, d_x,
                        Exec::kParallel);
  }
  tbb::parallel_for(0, num_tasks_, [&](int k) {
    BackwardRows(values, grads, k, x, d_y, k * rows_per_task, rows_per_task, scale, param_grads,
                 d_x, Exec::kSerial);
  });
}

void StackedAffine::InitFanInUniform(int task, Rng& rng) {
  nn::InitFanInUniform(in_dim_, out_dim_, rng, Weight(task), Bias(task));
}

void StackedAffine::InitScaledNormal(int task, float scale, Rng& rng) {
  nn::InitScaledNormal(in_dim_, out_dim_, scale, rng, Weight(task), Bias(task));
}

}  // namespace apb::nn
