// Helpers shared by the bench_nn sources: random operands and the GFLOP/s counter.
#pragma once

#include <benchmark/benchmark.h>

#include <cstdint>

#include "common/rng.h"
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

}  // namespace apb::nn::bench
