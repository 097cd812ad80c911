// One training step of Meta-DT's decision transformer (nn::DtTrainStep: forward with dropout,
// masked MSE, backward, clipping 0.25, AdamW) at the shapes of its cheetah-vel configuration:
// batch 128 sequences of K = 20 steps behind a prompt of 5 (75 tokens each), width 128,
// 3 layers, 1 head, MLP 512, dropout 0.1, state 20, action 6, z 16; random data, every step
// valid. Arguments: batch, threads. Counters: steps/s, tokens/s (batch x 75 per step), params
// (to compare with the peer's) and the transformer's GEMM GFLOP/s (3 x its forward flops:
// forward, input and weight gradients; the embeddings and the head are timed but not counted).
// The PyTorch peer of the same model, bench/peers/dt_train_torch.py, runs next to it in
// scripts/bench_dt.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <vector>

#include "nn/adam.h"
#include "nn/decision_transformer.h"
#include "nn/dt_train_step.h"
#include "nn_bench.h"

namespace apb::nn::bench {
namespace {

void BM_DtTrainStep(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  DecisionTransformerConfig config;  // the defaults are Meta-DT's cheetah-vel shapes
  config.state_dim = 20;
  config.act_dim = 6;
  config.max_timestep = 200;
  ParamSet params;
  const int group = params.AddGroup("dt");
  DecisionTransformer dt(params, "dt", config, group);
  params.Allocate();
  Rng rng(1);
  dt.Init(rng);
  const int64_t batch = state.range(0), n = batch * config.horizon;
  const int64_t np = batch * config.prompt_length;
  RowMatrix rtg = Random(n, 1, 2), s = Random(n, 20, 3), z = Random(n, 16, 4);
  RowMatrix a = 0.5 * Random(n, 6, 5).array().tanh();
  RowMatrix p_rtg = Random(np, 1, 6), p_s = Random(np, 20, 7), p_a = Random(np, 6, 8);
  std::vector<int32_t> t(n), p_t(np);
  for (int64_t i = 0; i < n; ++i) t[i] = static_cast<int32_t>(rng.Below(200));
  for (int64_t i = 0; i < np; ++i) p_t[i] = static_cast<int32_t>(rng.Below(200));
  const std::vector<uint8_t> mask(n, 1), p_mask(np, 1);
  const DtSegment seg{batch, config.horizon, View(rtg), View(s), View(z), View(a), t, mask};
  const DtSegment prompt{batch, config.prompt_length, View(p_rtg), View(p_s), ConstMatrixView{},
                         View(p_a), p_t, p_mask};
  Adam adam(params, {5e-5f, 0.9f, 0.999f, 1e-8f, 1e-4f});
  DtTrainConfig train;
  DtCache cache = dt.MakeCache(batch);
  // two untimed steps: first touch of the cache's pages, TBB's workers
  for (int warm = 0; warm < 2; ++warm)
    DtTrainStep(dt, params, group, seg, &prompt, seg.actions, train, adam, cache);
  for (auto _ : state) {
    const DtStepStats stats =
        DtTrainStep(dt, params, group, seg, &prompt, seg.actions, train, adam, cache);
    benchmark::DoNotOptimize(stats.loss);
  }
  const int64_t seq_len = 3 * (config.horizon + config.prompt_length);
  state.counters["steps/s"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["tokens/s"] =
      benchmark::Counter(double(batch * seq_len), benchmark::Counter::kIsIterationInvariantRate);
  SetFlops(state, 3.0 * dt.transformer().ForwardFlops(batch, seq_len));
  int64_t weights = 0;  // to compare with the peer's parameter count
  for (const TensorInfo& t : params.tensors()) weights += t.size;
  state.counters["params"] = double(weights);
}
BENCHMARK(BM_DtTrainStep)->ArgsProduct({{128}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace apb::nn::bench
