// Dataset write/read throughput for 1 M transitions (obs 17, act 6) per layout choice (every
// layout carries the CRC-32C of each dataset's values, docs/datasets.md), the CRC alone over
// the same bytes, and the cost of --dump on a 30-learner TD3 run's simulation (random actions,
// so nothing but stepping and dumping is timed; the baseline is the same run without the sink).
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <benchmark/benchmark.h>

#include "common/rng.h"
#include "rl/collect.h"
#include "rl/algos/td3_learner.h"
#include "storage/crc32c.h"
#include "storage/dataset.h"

namespace apb {
namespace {

constexpr int64_t kRows = 1'000'000, kObs = 17, kAct = 6, kBlock = 1000;
const char* kLayouts[] = {"none",          "none+fletcher32",
                          "gzip1",         "gzip1+fletcher32",
                          "shuffle-gzip1", "shuffle-gzip1+fletcher32",
                          "shuffle-gzip4", "shuffle-gzip4+fletcher32"};

// kRows distinct transitions, so compressed sizes are honest: observations are per-column
// random walks (smooth in time like real states), actions tanh of normals, rewards normal,
// episodes of 200 rows ending in a timeout. (kRows x kObs) etc.
struct Data {
  std::vector<float> obs, next_obs, act, rew;
  std::vector<uint8_t> term, trunc;
  Data() : obs(kRows * kObs), next_obs(kRows * kObs), act(kRows * kAct), rew(kRows),
           term(kRows), trunc(kRows) {
    Rng rng(1);
    std::vector<float> s(kObs);
    for (int64_t r = 0; r < kRows; ++r) {
      for (int64_t j = 0; j < kObs; ++j) {
        obs[r * kObs + j] = s[j];
        s[j] = 0.99f * s[j] + 0.1f * static_cast<float>(rng.Normal());
        next_obs[r * kObs + j] = s[j];
      }
      for (int64_t j = 0; j < kAct; ++j)
        act[r * kAct + j] = std::tanh(static_cast<float>(rng.Normal()));
      rew[r] = static_cast<float>(rng.Normal());
      trunc[r] = r % 200 == 199;
    }
  }
};

// Files go to $APB_BENCH_DIR (default /tmp): a tmpfs there (/dev/shm) leaves out the disk,
// whose speed is what fsync at Close waits for.
std::string BenchDir() {
  const char* dir = std::getenv("APB_BENCH_DIR");
  return dir ? dir : "/tmp";
}
std::string PathOf(int i) { return BenchDir() + "/apb_bench_" + std::string(kLayouts[i]) + ".h5"; }

// Adds the data in blocks of kBlock rows, as a collector would.
void WriteFile(int layout) {
  static const Data d;
  storage::DatasetInfo info{"halfcheetah", 0.0, 0, "bench", 200, APB_VERSION, kObs, kAct};
  auto w = storage::DatasetWriter::Create(PathOf(layout), info,
                                          storage::DatasetOptions::FromLayout(kLayouts[layout]));
  for (int64_t r = 0; r < kRows; r += kBlock)
    w->Add({d.obs.data() + r * kObs, kBlock * kObs}, {d.act.data() + r * kAct, kBlock * kAct},
           {d.rew.data() + r, kBlock}, {d.next_obs.data() + r * kObs, kBlock * kObs},
           {d.term.data() + r, kBlock}, {d.trunc.data() + r, kBlock}, kBlock);
  w->Close();
}

void BM_Write(benchmark::State& state) {
  const int layout = static_cast<int>(state.range(0));
  for (auto _ : state) WriteFile(layout);
  state.SetItemsProcessed(state.iterations() * kRows);
  state.counters["MiB"] = std::filesystem::file_size(PathOf(layout)) / 1048576.0;
  state.SetLabel(kLayouts[layout]);
}

// The integrity the default layout adds: CRC-32C over all values of the 1 M transitions
// (obs, next_obs, actions, rewards, flags: 161 MiB), as the writer computes it chunk by chunk.
void BM_Crc32c(benchmark::State& state) {
  static const Data d;
  uint32_t crc = 0;
  for (auto _ : state) {
    for (const std::vector<float>* v : {&d.obs, &d.next_obs, &d.act, &d.rew})
      crc = storage::Crc32c(crc, v->data(), v->size() * sizeof(float));
    crc = storage::Crc32c(crc, d.term.data(), d.term.size());
    crc = storage::Crc32c(crc, d.trunc.data(), d.trunc.size());
    benchmark::DoNotOptimize(crc);
  }
  state.SetItemsProcessed(state.iterations() * kRows);
}

void BM_Read(benchmark::State& state) {
  const int layout = static_cast<int>(state.range(0));
  WriteFile(layout);
  for (auto _ : state) benchmark::DoNotOptimize(storage::ReadDataset(PathOf(layout)).size());
  state.SetItemsProcessed(state.iterations() * kRows);
  state.SetLabel(kLayouts[layout]);
}

// 30 learners on halfcheetah, 300 steps of random actions; arg 1: dump every transition.
void BM_Td3Dump(benchmark::State& state) {
  const bool dump = state.range(0) != 0;
  for (auto _ : state) {
    rl::Td3RunConfig r;
    r.loop.family = "halfcheetah";
    r.loop.params.assign(30, 0.0);
    r.loop.steps = r.loop.start_steps = 300;
    r.loop.eval_every = 100000;
    r.loop.eval_episodes = 1;
    r.loop.buffer_size = 1000;
    state.PauseTiming();
    const auto t = rl::MakeTd3Loop(r);
    std::unique_ptr<rl::TransitionDumper> d;
    if (dump) {
      d = std::make_unique<rl::TransitionDumper>(BenchDir() + "/apb_bench_dump.h5",
                                                 r.loop.family, r.loop.params, 0,
                                                 17, 6, 1000);
      t->set_transition_sink([&](const rl::TransitionRows& rows) { d->Add(rows); });
    }
    state.ResumeTiming();
    t->Run(nullptr);
    if (d) d->Close();
  }
  state.SetItemsProcessed(state.iterations() * 300 * 30);
  state.SetLabel(dump ? "with --dump" : "no dump");
}

// The dump side alone of the docs' --dump measurement (30 learners, 4000 steps, one row per
// learner per step), construction to Close; arg: layout index.
void BM_Dumper(benchmark::State& state) {
  const int layout = static_cast<int>(state.range(0));
  constexpr int kLearners = 30, kSteps = 4000;
  const std::vector<double> params(kLearners, 1.0);
  const std::vector<float> obs(kLearners * kObs, 0.5f), act(kLearners * kAct, 0.1f),
      rew(kLearners, 1.0f);
  const std::vector<uint8_t> term(kLearners), trunc(kLearners);
  // chunks no larger than the run, as `apb td3 --dump` sets them
  storage::DatasetOptions options = storage::DatasetOptions::FromLayout(kLayouts[layout]);
  options.append.chunk_rows = kSteps;
  for (auto _ : state) {
    rl::TransitionDumper d(BenchDir() + "/apb_bench_dumper.h5", "cheetah-vel", params, 0, kObs,
                           kAct, 200, options);
    for (int t = 0; t < kSteps; ++t)
      d.Add({{kLearners, int(kObs), int(kAct), obs, act, rew, obs, term, trunc}, t + 1});
    d.Close();
  }
  state.SetItemsProcessed(state.iterations() * kLearners * kSteps);
  state.SetLabel(kLayouts[layout]);
}

BENCHMARK(BM_Write)->DenseRange(0, 7)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Read)->DenseRange(0, 7)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Crc32c)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Td3Dump)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Dumper)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
}  // namespace apb

BENCHMARK_MAIN();
