// SAC update throughput (Google Benchmark), the work of bench/peers/sac_update_torch.py: obs 17,
// act 6, 256-256 networks, learned temperature, random in-memory replay data, one update = one
// critic step, one actor step, one temperature step and the polyak step of the target critics,
// from a fresh minibatch each time.
//   single/<batch>/<threads>:  one learner
//   multi30/<batch>/<threads>: 30 independent learners in lockstep (apb sac --seeds 30, or 30
//                              tasks), against the peer's multi-batched mode
// Counters: updates/s and task_updates/s (= learners x updates/s). scripts/bench_sac runs this
// next to the PyTorch peer and prints the ratios. Each case prints SacLearner's stage split
// (LearningStages) to stderr.
#include <cstdio>
#include <memory>
#include <vector>

#include <benchmark/benchmark.h>
#include <oneapi/tbb/global_control.h>

#include "rl/algos/sac.h"

namespace apb::rl {
namespace {

constexpr int kObs = 17, kAct = 6;

std::unique_ptr<MultiTaskReplay> RandomReplay(int learners, int64_t size) {
  auto replay = std::make_unique<MultiTaskReplay>(learners, size, kObs, kAct);
  Rng rng(1);
  std::vector<float> o(learners * kObs), a(learners * kAct), r(learners), n(learners * kObs);
  const std::vector<uint8_t> no(learners, 0);
  for (int64_t i = 0; i < size; ++i) {
    for (auto* v : {&o, &a, &r, &n})
      for (float& x : *v) x = static_cast<float>(rng.Uniform(-1, 1));
    replay->AddRows(o, a, r, n, no, no);
  }
  return replay;
}

void RunUpdates(benchmark::State& state, int learners) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(1));
  SacConfig c;
  c.batch_size = static_cast<int>(state.range(0));
  SacLearner sac(c, {.num_learners = learners, .obs_dim = kObs, .act_dim = kAct, .seed = 1});
  const auto replay = RandomReplay(learners, 20000);
  for (int i = 0; i < 10; ++i) sac.Update(*replay);  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(sac.Update(*replay));
  state.counters["updates/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
  state.counters["task_updates/s"] =
      benchmark::Counter(state.iterations() * learners, benchmark::Counter::kIsRate);
  std::fprintf(stderr, "# %d learners, batch %lld, %lld threads: %lld updates: %s s\n", learners,
               static_cast<long long>(state.range(0)), static_cast<long long>(state.range(1)),
               static_cast<long long>(sac.num_updates()), sac.LearningStages().c_str());
}

void BM_SacSingle(benchmark::State& state) { RunUpdates(state, 1); }
void BM_SacMulti30(benchmark::State& state) { RunUpdates(state, 30); }

BENCHMARK(BM_SacSingle)
    ->ArgsProduct({{256, 512}, {1, 2}})
    ->ArgNames({"batch", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SacMulti30)
    ->ArgsProduct({{256}, {1, 2}})
    ->ArgNames({"batch", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace apb::rl

// main: bench/bench_main.cc
