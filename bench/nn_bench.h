// Helpers shared by the bench_nn sources: random operands and the GFLOP/s counter.
#pragma once

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cstdint>
#include <vector>

#include "common/rng.h"
#include "nn/mlp.h"
#include "nn/tensor.h"

namespace apb::nn::bench {

inline RowMatrix Random(int64_t rows, int64_t cols, uint64_t seed) {
  Rng rng(seed);
  RowMatrix m(rows, cols);
  for (int64_t i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.Normal());
  return m;
}

inline void SetFlops(benchmark::State& state, double flops_per_iteration) {
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops_per_iteration * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

struct MlpShape {
  int tasks;
  std::vector<int64_t> dims;
  Activation hidden, output;
};

enum class MlpPass {
  kForward,      // forward only (acting, rollouts)
  kWeightGrads,  // forward + backward with weight gradients, no input gradient
  kAllGrads,     // the same with the input gradient as well
};

// One Mlp over shape.tasks x rows_per_task rows on range(1) threads.
inline void RunMlp(benchmark::State& state, const MlpShape& shape, int64_t rows_per_task,
                   MlpPass pass) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  ParamSet params;
  Mlp mlp(params, "m", shape.tasks, shape.dims, shape.hidden, shape.output, params.AddGroup("g"));
  params.Allocate();
  Rng rng(6);
  for (int k = 0; k < shape.tasks; ++k) mlp.InitFanInUniform(k, rng);
  const int64_t rows = shape.tasks * rows_per_task;
  RowMatrix x = Random(rows, shape.dims.front(), 7), dy = Random(rows, shape.dims.back(), 8);
  RowMatrix dx(rows, shape.dims.front());
  MatrixView dx_view = View(dx);
  MlpCache cache = mlp.MakeCache(rows);
  for (auto _ : state) {
    mlp.Forward(View(x), rows_per_task, cache);
    if (pass != MlpPass::kForward) {
      params.ZeroGrad();
      mlp.Backward(View(x), View(dy), rows_per_task, cache, 1.0f, true,
                   pass == MlpPass::kAllGrads ? &dx_view : nullptr);
    }
    benchmark::DoNotOptimize(params.grads().data());
    benchmark::DoNotOptimize(cache.out.back().data());
  }
  const double forward = mlp.ForwardFlops(rows);
  const double first = 2.0 * rows * shape.dims[0] * shape.dims[1];  // its input gradient
  SetFlops(state, pass == MlpPass::kForward    ? forward
                  : pass == MlpPass::kAllGrads ? 3 * forward
                                               : 3 * forward - first);
}

}  // namespace apb::nn::bench
