// GFLOP/s of the sequence models' GEMM shapes (GEMM flops only; the elementwise work is timed
// but not counted), next to BM_LargeGemmTiled of the same binary. Arguments: batch, threads
// (and steps).
//  - VariBAD: nn::Gru of width 128 over a batch of sequences, input 64 (its state, action and
//    reward embeddings): one acting step, (B x 64)(64 x 384) and (B x 128)(128 x 384) and the
//    gates; and training over 50 steps, forward and backward through time (input, hidden and
//    weight gradients).
// The attention block of Meta-DT: nn_attention.cc.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "nn/gru.h"
#include "nn_bench.h"

namespace apb::nn::bench {
namespace {

// ---- VariBAD: the nn::Gru layer, input 64, width 128 ----
constexpr int64_t kGruIn = 64, kGruWidth = 128;

struct GruBench {
  ParamSet params;
  Gru gru;
  GruBench() : gru(params, "gru", kGruIn, kGruWidth, params.AddGroup("g")) {
    params.Allocate();
    Rng rng(3);
    gru.InitOrthogonal(rng);
  }
};

// One acting step of `batch` rows: Gru::Step (the rollout's per-step belief update).
void BM_GruStep(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  const int64_t batch = state.range(0);
  GruBench b;
  GruCache cache = b.gru.MakeCache(1, batch);
  RowMatrix x = Random(batch, kGruIn, 1), h = Random(batch, kGruWidth, 2);
  for (auto _ : state) {
    b.gru.Step(View(x), {}, View(h), cache);
    benchmark::DoNotOptimize(h.data());
  }
  SetFlops(state, b.gru.StepFlops(batch));
}

// Training over range(2) steps of `batch` sequences: Forward, then Backward with input and
// weight gradients (VariBAD's VAE: 10 trajectories, TBPTT chunks of 50 steps).
void BM_GruSequenceTrain(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  const int64_t batch = state.range(0), steps = state.range(2), rows = batch * steps;
  GruBench b;
  GruCache cache = b.gru.MakeCache(steps, batch);
  RowMatrix x = Random(rows, kGruIn, 1), h0 = Random(batch, kGruWidth, 2);
  RowMatrix d_out = Random(rows, kGruWidth, 7), d_x(rows, kGruIn);
  MatrixView d_xv = View(d_x);
  auto pass = [&] {
    b.gru.Forward(View(x), steps, View(h0), {}, cache);
    b.params.ZeroGrad();
    b.gru.Backward(View(x), steps, View(d_out), {}, 0, cache, 1.0f, true, &d_xv, nullptr);
  };
  pass();  // first touch of the cache's pages (slow in this VM) outside the timing
  for (auto _ : state) {
    pass();
    benchmark::DoNotOptimize(b.params.grads().data());
  }
  SetFlops(state, 3 * steps * b.gru.StepFlops(batch));
}

BENCHMARK(BM_GruStep)
    ->ArgsProduct({{16, 64, 400}, {1, 2}})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_GruSequenceTrain)
    ->ArgsProduct({{10, 16, 400}, {1, 2}, {50}})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

}  // namespace
}  // namespace apb::nn::bench
