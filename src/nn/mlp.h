// A multilayer perceptron of StackedAffine layers, for num_tasks tasks at once:
// dims = {in, h1, ..., out}, `hidden` after every layer but the last, `output` after the last.
// num_tasks == 1 is the shared backbone: every layer is one GEMM over all rows, split over
// threads. num_tasks > 1 (per-task critics) runs each task's whole chain on one thread, in
// parallel over tasks.
// Functional forms take the weights from a flat vector laid out like the ParamSet slab and write
// gradients to another (nn/stacked_affine.h): MAML/ANIL/CAVIA evaluate the policy at
// θ' = θ - α∇L, and a trust-region line search at θ + step, without writing the stored weights.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"
#include "nn/activation.h"
#include "nn/params.h"
#include "nn/stacked_affine.h"
#include "nn/tensor.h"

namespace apb::nn {

// Caller-owned workspace of one Mlp, sized once for the largest row count.
struct MlpCache {
  int64_t capacity = 0;
  std::vector<RowMatrix> out;  // out[l]: (capacity x dims[l+1]), layer l after its activation
  RowMatrix scratch_a;         // (capacity x max(dims)) gradient ping-pong
  RowMatrix scratch_b;         // (capacity x max(dims))
};

class Mlp {
 public:
  // Registers "<name>.<l>.weight/bias" for every layer l in `group` of `params`.
  Mlp(ParamSet& params, const std::string& name, int num_tasks, std::vector<int64_t> dims,
      Activation hidden, Activation output, int group);
  Mlp(const Mlp&) = delete;
  Mlp& operator=(const Mlp&) = delete;

  MlpCache MakeCache(int64_t max_rows) const;

  // Forward of x (num_tasks*rows_per_task x in_dim); the result is Output(cache, rows).
  // x must stay unchanged until the matching Backward.
  void Forward(ConstMatrixView x, int64_t rows_per_task, MlpCache& cache) const;
  // The same for rows [r0, r0 + n) only, all of task k; safe for disjoint rows concurrently.
  void ForwardRows(int task, ConstMatrixView x, int64_t r0, int64_t n, MlpCache& cache,
                   Exec exec) const;
  // (rows x out_dim) view of the last forward's output.
  ConstMatrixView Output(const MlpCache& cache, int64_t rows) const;
  MatrixView MutableOutput(MlpCache& cache, int64_t rows) const;

  // Backward of the last Forward given d_y (rows x out_dim). d_x (rows x in_dim; null to skip)
  // is overwritten; weight gradients accumulate (scaled by `scale`) unless `param_grads` is
  // false or the group is frozen, in which case only input gradients are computed.
  void Backward(ConstMatrixView x, ConstMatrixView d_y, int64_t rows_per_task, MlpCache& cache,
                float scale, bool param_grads, MatrixView* d_x);
  // The same for rows [r0, r0 + n) of task k; concurrent calls for disjoint rows are safe when
  // they write no weight gradients or belong to different tasks.
  void BackwardRows(int task, ConstMatrixView x, ConstMatrixView d_y, int64_t r0, int64_t n,
                    MlpCache& cache, float scale, bool param_grads, MatrixView* d_x,
                    Exec exec);

  // Functional forms: the same maths at the weights in `values` (params.size() floats, laid
  // out like the slab), weight gradients accumulating into `grads` (the same size; may be
  // empty when param_grads is false or the group is frozen). The stored weights and gradients
  // are not touched; apb::Error for wrong sizes. Bit-identical to the forms above at
  // values == params.values(). Concurrent *Rows calls on disjoint rows are safe when they write
  // different grads vectors, whatever their tasks.
  void Forward(std::span<const float> values, ConstMatrixView x, int64_t rows_per_task,
               MlpCache& cache) const;
  void ForwardRows(std::span<const float> values, int task, ConstMatrixView x, int64_t r0,
                   int64_t n, MlpCache& cache, Exec exec) const;
  void Backward(std::span<const float> values, std::span<float> grads, ConstMatrixView x,
                ConstMatrixView d_y, int64_t rows_per_task, MlpCache& cache, float scale,
                bool param_grads, MatrixView* d_x) const;
  void BackwardRows(std::span<const float> values, std::span<float> grads, int task,
                    ConstMatrixView x, ConstMatrixView d_y, int64_t r0, int64_t n, MlpCache& cache,
                    float scale, bool param_grads, MatrixView* d_x, Exec exec) const;

  void InitFanInUniform(int task, Rng& rng);

  int num_tasks() const { return num_tasks_; }
  int64_t in_dim() const { return dims_.front(); }
  int64_t out_dim() const { return dims_.back(); }
  const std::vector<int64_t>& dims() const { return dims_; }
  int group() const { return group_; }
  StackedAffine& layer(int l) { return layers_[l]; }
  const StackedAffine& layer(int l) const { return layers_[l]; }
  ParamSet& params() { return layers_.front().params(); }
  const ParamSet& params() const { return layers_.front().params(); }
  int num_layers() const { return static_cast<int>(layers_.size()); }
  // GEMM flops of one forward (backward with weight gradients: twice this) over `rows` rows.
  double ForwardFlops(int64_t rows) const;

 private:
  void CheckRows(int64_t rows_per_task, const MlpCache& cache) const;
  void CheckSlabs(std::span<const float> values, std::span<float> grads, bool param_grads) const;

  int num_tasks_;
  std::vector<int64_t> dims_;
  Activation hidden_, output_;
  int group_;
  std::vector<StackedAffine> layers_;
};

}  // namespace apb::nn
