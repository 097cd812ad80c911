#include "nn/embedding.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace apb::nn {
namespace {
constexpr int64_t kRowGrain = 64;
constexpr int64_t kColChunk = 32;
}  // namespace

Embedding::Embedding(ParamSet& params, const std::string& name, int64_t num, int64_t dim,
                     int group)
    : params_(&params), name_(name), num_(num), dim_(dim), group_(group) {
  if (num <= 0 || dim <= 0) throw Error("nn: Embedding '" + name + "' needs positive num, dim");
  table_ = params.AddTensor(name + ".weight", {num, dim}, group);
}

void Embedding::InitNormal(float scale, Rng& rng) {
  float* t = Table();
  for (int64_t i = 0; i < num_ * dim_; ++i) t[i] = static_cast<float>(scale * rng.Normal());
}

void Embedding::CheckIndices(std::span<const int32_t> idx, int64_t rows, int64_t cols) const {
  if (static_cast<int64_t>(idx.size()) != rows || cols != dim_) {
    throw Error("nn: Embedding '" + name_ + "' got " + std::to_string(idx.size()) +
                " indices for (" + std::to_string(rows) + " x " + std::to_string(cols) +
                ") rows of width " + std::to_string(dim_));
  }
  for (size_t r = 0; r < idx.size(); ++r) {
    if (idx[r] < 0 || idx[r] >= num_) {
      throw Error("nn: Embedding '" + name_ + "' index " + std::to_string(idx[r]) + " at row " +
                  std::to_string(r) + " is outside [0, " + std::to_string(num_) + ")");
    }
  }
}

void Embedding::AddForward(std::span<const int32_t> idx, MatrixView y) const {
  CheckIndices(idx, y.rows, y.cols);
  const float* t = Table();
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, y.rows, kRowGrain), [&](const auto& range) {
    for (int64_t r = range.begin(); r < range.end(); ++r) {
      const float* tr = t + int64_t{idx[r]} * dim_;
      float* yr = y.Row(r);
      for (int64_t j = 0; j < dim_; ++j) yr[j] += tr[j];
    }
  });
}

void Embedding::Backward(std::span<const int32_t> idx, ConstMatrixView d_y) {
  CheckIndices(idx, d_y.rows, d_y.cols);
  if (params_->frozen(group_)) return;
  float* g = params_->Grad(table_);
  // columns split over threads; each chunk adds the rows in row order (a fixed sum order)
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, dim_, kColChunk), [&](const auto& range) {
    for (int64_t r = 0; r < d_y.rows; ++r) {
      float* gr = g + int64_t{idx[r]} * dim_;
      const float* dr = d_y.Row(r);
      for (int64_t j = range.begin(); j < range.end(); ++j) gr[j] += dr[j];
    }
  });
}

}  // namespace apb::nn
