#include "nn/mlp.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <utility>

namespace apb::nn {

Mlp::Mlp(ParamSet& params, const std::string& name, int num_tasks, std::vector<int64_t> dims,
         Activation hidden, Activation output, int group)
    : num_tasks_(num_tasks), dims_(std::move(dims)), hidden_(hidden), output_(output),
      group_(group) {
  if (dims_.size() < 2) throw Error("nn: Mlp '" + name + "' needs at least in and out dims");
  layers_.reserve(dims_.size() - 1);
  for (size_t l = 0; l + 1 < dims_.size(); ++l) {
    layers_.emplace_back(params, name + "." + std::to_string(l), num_tasks, dims_[l],
                         dims_[l + 1], group);
  }
}

MlpCache Mlp::MakeCache(int64_t max_rows) const {
  MlpCache c;
  c.capacity = max_rows;
  const int64_t widest = *std::max_element(dims_.begin(), dims_.end());
  for (size_t l = 1; l < dims_.size(); ++l) c.out.emplace_back(max_rows, dims_[l]);
  c.scratch_a.resize(max_rows, widest);
  c.scratch_b.resize(max_rows, widest);
  return c;
}

void Mlp::CheckRows(int64_t rows_per_task, const MlpCache& cache) const {
  if (rows_per_task < 0 || num_tasks_ * rows_per_task > cache.capacity) {
    throw Error("nn: Mlp row count " + std::to_string(num_tasks_ * rows_per_task) +
                " exceeds its cache capacity " + std::to_string(cache.capacity));
  }
}

ConstMatrixView Mlp::Output(const MlpCache& cache, int64_t rows) const {
  return TopRows(cache.out.back(), rows);
}
MatrixView Mlp::MutableOutput(MlpCache& cache, int64_t rows) const {
  return TopRows(cache.out.back(), rows);
}

void Mlp::CheckSlabs(std::span<const float> values, std::span<float> grads,
                     bool param_grads) const {
  const int64_t size = params().size();
  if (static_cast<int64_t>(values.size()) != size ||
      (layers_.front().WritesWeightGrads(param_grads) &&
       static_cast<int64_t>(grads.size()) != size)) {
    throw Error("nn: Mlp values/grads of " + std::to_string(values.size()) + "/" +
                std::to_string(grads.size()) + " floats for a ParamSet slab of " +
                std::to_string(size));
  }
}

// ---- at the ParamSet's own slab ----

void Mlp::ForwardRows(int task, ConstMatrixView x, int64_t r0, int64_t n, MlpCache& cache,
                      Exec exec) const {
  ForwardRows(params().values(), task, x, r0, n, cache, exec);
}

void Mlp::Forward(ConstMatrixView x, int64_t rows_per_task, MlpCache& cache) const {
  Forward(params().values(), x, rows_per_task, cache);
}

void Mlp::BackwardRows(int task, ConstMatrixView x, ConstMatrixView d_y, int64_t r0, int64_t n,
                       MlpCache& cache, float scale, bool param_grads, MatrixView* d_x, Exec exec) {
  BackwardRows(params().values(), params().grads(), task, x, d_y, r0, n, cache, scale, param_grads,
               d_x, exec);
}

void Mlp::Backward(ConstMatrixView x, ConstMatrixView d_y, int64_t rows_per_task, MlpCache& cache,
                   float scale, bool param_grads, MatrixView* d_x) {
  Backward(params().values(), params().grads(), x, d_y, rows_per_task, cache, scale, param_grads,
           d_x);
}

// ---- at caller-owned slab-shaped vectors ----

void Mlp::ForwardRows(std::span<const float> values, int task, ConstMatrixView x, int64_t r0,
                      int64_t n, MlpCache& cache, Exec exec) const {
  const int64_t rows = r0 + n;  // the views below reach row r0 + n - 1
  for (int l = 0; l < num_layers(); ++l) {
    ConstMatrixView in = l == 0 ? x : TopRows(cache.out[l - 1], rows);
    MatrixView out = TopRows(cache.out[l], rows);
    layers_[l].ForwardRows(values, task, in, r0, n, out, exec);
    ActivationForward(l + 1 == num_layers() ? output_ : hidden_, n * out.cols, out.Row(r0), exec);
  }
}

void Mlp::Forward(std::span<const float> values, ConstMatrixView x, int64_t rows_per_task,
                  MlpCache& cache) const {
  CheckRows(rows_per_task, cache);
  CheckShape("Mlp x", x, num_tasks_ * rows_per_task, in_dim());
  CheckSlabs(values, {}, false);
  if (num_tasks_ == 1) return ForwardRows(values, 0, x, 0, rows_per_task, cache, Exec::kParallel);
  tbb::parallel_for(0, num_tasks_, [&](int k) {
    ForwardRows(values, k, x, k * rows_per_task, rows_per_task, cache, Exec::kSerial);
  });
}

void Mlp::BackwardRows(std::span<const float> values, std::span<float> grads, int task,
                       ConstMatrixView x, ConstMatrixView d_y, int64_t r0, int64_t n,
                       MlpCache& cache, float scale, bool param_grads, MatrixView* d_x,
                       Exec exec) const {
  const int64_t rows = r0 + n;  // the views below reach row r0 + n - 1
  const int num = num_layers();
  // Rows [r0, r0 + n) keep their gradients in their own slice [r0 * widest, (r0 + n) * widest)
  // of each scratch buffer, whatever the layer width, so disjoint row ranges running in
  // parallel never share memory. The view is shifted so that its Row(r0) starts that slice.
  const int64_t widest = cache.scratch_a.cols();
  auto slice_view = [&](float* base, int64_t cols) {
    return MatrixView{base + r0 * (widest - cols), rows, cols};
  };
  // d_z of the last layer, in scratch_a
  MatrixView cur = slice_view(cache.scratch_a.data(), out_dim());
  ActivationBackward(output_, n * out_dim(), cache.out.back().data() + r0 * out_dim(),
                     d_y.Row(r0), cur.Row(r0), exec);
  float* cur_base = cache.scratch_a.data();
  float* other_base = cache.scratch_b.data();
  for (int l = num - 1; l >= 0; --l) {
    ConstMatrixView in = l == 0 ? x : TopRows(cache.out[l - 1], rows);
    MatrixView next = slice_view(other_base, dims_[l]);
    MatrixView* d_in = l == 0 ? d_x : &next;
    layers_[l].BackwardRows(values, grads, task, in, cur, r0, n, scale, param_grads, d_in, exec);
    if (l == 0) break;
    ActivationBackward(hidden_, n * dims_[l], in.Row(r0), next.Row(r0), next.Row(r0), exec);
    std::swap(cur_base, other_base);
    cur = next;
  }
}

void Mlp::Backward(std::span<const float> values, std::span<float> grads, ConstMatrixView x,
                   ConstMatrixView d_y, int64_t rows_per_task, MlpCache& cache, float scale,
                   bool param_grads, MatrixView* d_x) const {
  CheckRows(rows_per_task, cache);
  const int64_t rows = num_tasks_ * rows_per_task;
  CheckShape("Mlp x", x, rows, in_dim());
  CheckShape("Mlp d_y", d_y, rows, out_dim());
  if (d_x != nullptr) CheckShape("Mlp d_x", *d_x, rows, in_dim());
  CheckSlabs(values, grads, param_grads);
  if (num_tasks_ == 1) {
    return BackwardRows(values, grads, 0, x, d_y, 0, rows_per_task, cache, scale, param_grads, d_x,
                        Exec::kParallel);
  }
  tbb::parallel_for(0, num_tasks_, [&](int k) {
    BackwardRows(values, grads, k, x, d_y, k * rows_per_task, rows_per_task, cache, scale,
                 param_grads, d_x, Exec::kSerial);
  });
}

void Mlp::InitFanInUniform(int task, Rng& rng) {
  for (auto& layer : layers_) layer.InitFanInUniform(task, rng);
}

double Mlp::ForwardFlops(int64_t rows) const {
  double flops = 0;
  for (size_t l = 0; l + 1 < dims_.size(); ++l) flops += 2.0 * rows * dims_[l] * dims_[l + 1];
  return flops;
}

}  // namespace apb::nn
