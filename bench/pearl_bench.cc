// PEARL update throughput (Google Benchmark), the work of bench/peers/pearl_update_torch.py: obs
// 17, act 6 (cheetah-vel), oyster's sizes (encoder 3 x 200, latent 5; Q1, Q2, V and target V
// 3 x 300; the policy 2 x 256 of the APB preset), a meta-batch of 16 tasks x 256 RL rows and 100
// context transitions each, random in-memory buffers of 30 tasks. One update = sampling, the
// encoder's forward, the critic step with the encoder's gradient through z and the KL, the
// policy and V steps and the target V's polyak step (PearlLearner::Update).
//   pearl/<threads>
// Counters: updates/s and task_updates/s (= 16 x updates/s). bench/peers/bench_pearl.sh runs
// this next to the PyTorch peer and prints the ratios; each case prints the stage split.
#include <cstdio>
#include <vector>

#include <benchmark/benchmark.h>
#include <oneapi/tbb/global_control.h>

#include "rl/algos/pearl.h"

namespace apb::rl {
namespace {

constexpr int kObs = 17, kAct = 6, kTasks = 30;

void Fill(MultiTaskReplay& replay, int64_t per_task) {
  Rng rng(1);
  std::vector<float> o(kObs), a(kAct), n(kObs);
  for (int k = 0; k < replay.num_tasks(); ++k)
    for (int64_t i = 0; i < per_task; ++i) {
      for (auto* v : {&o, &a, &n})
        for (float& x : *v) x = static_cast<float>(rng.Uniform(-1, 1));
      replay.mutable_task(k).Add(o, a, static_cast<float>(rng.Uniform(-1, 1)), n, false, false);
    }
}

void BM_PearlUpdate(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  PearlLearner pearl(PearlConfig{}, PearlSacDefaults(), {kObs, kAct, kTasks, 1});
  MultiTaskReplay rl(kTasks, 2000, kObs, kAct), enc(kTasks, 400, kObs, kAct);
  Fill(rl, 2000);
  Fill(enc, 400);
  for (int i = 0; i < 3; ++i) pearl.Update(rl, enc);  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(pearl.Update(rl, enc));
  const int tasks = pearl.config().meta_batch;
  state.counters["updates/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
  state.counters["task_updates/s"] =
      benchmark::Counter(state.iterations() * tasks, benchmark::Counter::kIsRate);
  std::fprintf(stderr, "# pearl, %lld threads: %lld updates: %s s\n",
               static_cast<long long>(state.range(0)),
               static_cast<long long>(pearl.sac().num_updates()), pearl.LearningStages().c_str());
}

BENCHMARK(BM_PearlUpdate)->ArgsProduct({{1, 2}})->ArgNames({"threads"})->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace apb::rl

// main: bench/bench_main.cc
