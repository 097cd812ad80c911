// GFLOP/s of the src/nn kernels (forward + backward, GEMM flops only) next to a large square
// GEMM measured in the same binary. Arguments: rows, threads (TBB global_control).
//   build/bench/bench_nn --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
//     --benchmark_min_time=1
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "nn/affine.h"
#include "nn/gemm.h"
#include "nn/mlp.h"
#include "nn/twin_critic.h"
#include "nn_bench.h"

namespace apb::nn {
namespace {

using bench::MlpPass;
using bench::Random;
using bench::RunMlp;
using bench::SetFlops;

// ---- baseline: large square GEMM, our tiled wrapper and Eigen's own product ----
void BM_LargeGemmTiled(benchmark::State& state) {
  const int64_t n = state.range(0);
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  RowMatrix a = Random(n, n, 1), b = Random(n, n, 2), c(n, n);
  for (auto _ : state) {
    Gemm(Trans::kNo, Trans::kNo, n, n, n, 1.0f, a.data(), n, b.data(), n, 0.0f, c.data(), n,
         Exec::kParallel);
    benchmark::DoNotOptimize(c.data());
  }
  SetFlops(state, 2.0 * n * n * n);
}
BENCHMARK(BM_LargeGemmTiled)->Args({2048, 1})->Args({2048, 2})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_LargeGemmEigen(benchmark::State& state) {  // single-threaded: no OpenMP in this build
  const int64_t n = state.range(0);
  RowMatrix a = Random(n, n, 1), b = Random(n, n, 2), c(n, n);
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
  }
  SetFlops(state, 2.0 * n * n * n);
}
BENCHMARK(BM_LargeGemmEigen)->Args({2048, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

// ---- one 256 -> 256 affine layer: forward, d_x and d_w ----
void BM_Layer256(benchmark::State& state) {
  const int64_t rows = state.range(0), d = 256;
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  RowMatrix x = Random(rows, d, 3), w = Random(d, d, 4), b = Random(1, d, 5), y(rows, d);
  RowMatrix dx(rows, d), dw = RowMatrix::Zero(d, d), db = RowMatrix::Zero(1, d);
  for (auto _ : state) {
    AffineForward(rows, d, d, x.data(), w.data(), b.data(), y.data(), Exec::kParallel);
    AffineBackward(rows, d, d, x.data(), w.data(), y.data(), 1.0f, dx.data(), dw.data(),
                   db.data(), Exec::kParallel);
    benchmark::DoNotOptimize(dw.data());
  }
  SetFlops(state, 3 * 2.0 * rows * d * d);
}
BENCHMARK(BM_Layer256)->ArgsProduct({{256, 512, 7680}, {1, 2}})->Unit(benchmark::kMicrosecond)->UseRealTime();

// (a) one critic network (17+6) -> 256 -> 256 -> 1, batch = range(0)
void BM_Critic(benchmark::State& state) {
  RunMlp(state, {1, {23, 256, 256, 1}, Activation::kRelu, Activation::kNone}, state.range(0),
         MlpPass::kWeightGrads);
}
BENCHMARK(BM_Critic)->ArgsProduct({{256, 512}, {1, 2}})->Unit(benchmark::kMicrosecond)->UseRealTime();

// (b) the shared backbone 17 -> 256 -> 256 -> 6 over 30 tasks x range(0) rows, d_x for g
void BM_Backbone30(benchmark::State& state) {
  RunMlp(state, {1, {17, 256, 256, 6}, Activation::kRelu, Activation::kNone},
         30 * state.range(0), MlpPass::kAllGrads);
}
BENCHMARK(BM_Backbone30)->ArgsProduct({{256}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

// (c) 30 tasks' twin critics, batch range(0) per task, both heads, weight gradients
void BM_TwinCritics30(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  TwinCriticConfig cfg;
  cfg.num_tasks = 30;
  cfg.obs_dim = 17;
  cfg.act_dim = 6;
  TwinCritic q(cfg);
  Rng rng(9);
  for (int k = 0; k < cfg.num_tasks; ++k) q.InitFanInUniform(k, rng);
  const int64_t b = state.range(0), rows = cfg.num_tasks * b;
  RowMatrix obs = Random(rows, 17, 10), act = Random(rows, 6, 11), dq = Random(rows, 1, 12);
  TwinCriticCache cache = q.MakeCache(rows);
  for (auto _ : state) {
    q.params().ZeroGrad();
    q.Forward(View(obs), View(act), b, Heads::kBoth, cache);
    q.Backward(View(dq), View(dq), b, true, cache, nullptr);
    benchmark::DoNotOptimize(q.params().grads().data());
  }
  SetFlops(state, 3 * q.ForwardFlops(rows) - 2 * 2.0 * rows * 23 * 256);
}
BENCHMARK(BM_TwinCritics30)->ArgsProduct({{256}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace apb::nn

// main: bench/bench_main.cc
