// TD3 update throughput (Google Benchmark), the work of ../shared/peers/td3_update_torch.py:
// obs 17, act 6, 256-256 networks, random in-memory replay data, one update = one critic step
// (+ the delayed actor and target step every 2nd time), a fresh minibatch each time.
//   single/<batch>/<threads>:  one task (our actor carries the APB adapters g, h as well)
//   multi/<batch>/<threads>:   30 tasks, shared backbone + per-task adapters and twin critics
// Counters: updates/s and task_updates/s (= tasks x updates/s). scripts/bench_td3 runs this
// next to the PyTorch peer and prints the ratios.
#include <memory>

#include <benchmark/benchmark.h>
#include <oneapi/tbb/global_control.h>

#include "rl/algos/td3.h"

namespace apb::rl {
namespace {

constexpr int kObs = 17, kAct = 6;

std::unique_ptr<MultiTaskReplay> RandomReplay(int tasks, int64_t size) {
  auto replay = std::make_unique<MultiTaskReplay>(tasks, size, kObs, kAct);
  Rng rng(1);
  std::vector<float> o(tasks * kObs), a(tasks * kAct), r(tasks), n(tasks * kObs);
  const std::vector<uint8_t> no(tasks, 0);
  for (int64_t i = 0; i < size; ++i) {
    for (auto* v : {&o, &a, &r, &n})
      for (float& x : *v) x = static_cast<float>(rng.Uniform(-1, 1));
    replay->AddRows(o, a, r, n, no, no);
  }
  return replay;
}

void RunUpdates(benchmark::State& state, int tasks, bool shared) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(1));
  Td3Config c;
  c.num_tasks = tasks;
  c.obs_dim = kObs;
  c.act_dim = kAct;
  c.batch_size = static_cast<int>(state.range(0));
  c.shared_backbone = shared;
  Td3 td3(c);
  const auto replay = RandomReplay(tasks, 20000);
  for (int i = 0; i < 10; ++i) td3.Update(*replay);  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(td3.Update(*replay));
  state.counters["updates/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
  state.counters["task_updates/s"] =
      benchmark::Counter(state.iterations() * tasks, benchmark::Counter::kIsRate);
}

void BM_Td3Single(benchmark::State& state) { RunUpdates(state, 1, false); }
void BM_Td3Multi30(benchmark::State& state) { RunUpdates(state, 30, true); }

BENCHMARK(BM_Td3Single)->ArgsProduct({{256, 512}, {1, 2}})->ArgNames({"batch", "threads"})
    ->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Td3Multi30)->ArgsProduct({{256}, {1, 2}})->ArgNames({"batch", "threads"})
    ->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace apb::rl

// main: bench/bench_main.cc
