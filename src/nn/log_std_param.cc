#include "nn/log_std_param.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace apb::nn {

LogStdParam::LogStdParam(ParamSet& params, const std::string& name, int num_tasks, int64_t dim)
    : params_(&params), num_tasks_(num_tasks), dim_(dim) {
  if (num_tasks <= 0 || dim <= 0) {
    throw Error("nn: log-std '" + name + "' needs positive num_tasks and dim");
  }
  group_ = params.AddGroup(name);
  tensor_ = num_tasks == 1 ? params.AddTensor(name, {dim}, group_)
                           : params.AddTensor(name, {num_tasks, dim}, group_);
}

void LogStdParam::Init(float std) {
  if (!(std > 0.0f)) throw Error("nn: log-std init std must be positive");
  float* v = params_->Value(tensor_);
  std::fill(v, v + num_tasks_ * dim_, std::log(std));
}

void LogStdParam::CheckSlab(const char* what, size_t size) const {
  if (static_cast<int64_t>(size) != params_->size()) {
    throw Error("nn: log-std '" + params_->tensors()[tensor_].name + "' " + what + " has " +
                std::to_string(size) + " floats, its ParamSet slab " +
                std::to_string(params_->size()));
  }
}

ConstMatrixView LogStdParam::Values() const { return {params_->Value(tensor_), num_tasks_, dim_}; }

MatrixView LogStdParam::MutableValues() { return {params_->Value(tensor_), num_tasks_, dim_}; }

ConstMatrixView LogStdParam::Values(std::span<const float> values) const {
  CheckSlab("values", values.size());
  return {values.data() + Offset(), num_tasks_, dim_};
}

MatrixView LogStdParam::Grads() {
  if (params_->frozen(group_)) return {};
  return {params_->Grad(tensor_), num_tasks_, dim_};
}

MatrixView LogStdParam::Grads(std::span<float> grads) const {
  if (params_->frozen(group_)) return {};
  CheckSlab("grads", grads.size());
  return {grads.data() + Offset(), num_tasks_, dim_};
}

}  // namespace apb::nn
