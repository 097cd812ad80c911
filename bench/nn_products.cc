// GFLOP/s of single nn::Gemm calls with the shapes the TD3/APB networks use
// (nn_product_shapes.h), one thread. Compare with BM_LargeGemmTiled of the same binary.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <string>

#include "nn/gemm.h"
#include "nn_bench.h"
#include "nn_product_shapes.h"

namespace apb::nn::bench {
namespace {

void BM_Product(benchmark::State& state, Product p) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, 1);
  const int64_t rows = state.range(0);
  int64_t m, n, k;
  ProductShape(p, rows, m, n, k);
  RowMatrix a = p.ta == N ? Random(m, k, 1) : Random(k, m, 1);
  RowMatrix b = p.tb == N ? Random(k, n, 2) : Random(n, k, 2);
  RowMatrix c = Random(m, n, 3);
  const float beta = p.ta == T ? 1.0f : 0.0f;  // weight gradients accumulate
  for (auto _ : state) {
    Gemm(p.ta, p.tb, m, n, k, 1.0f, a.data(), a.cols(), b.data(), b.cols(), beta, c.data(),
         c.cols(), Exec::kSerial);
    benchmark::DoNotOptimize(c.data());
  }
  SetFlops(state, 2.0 * m * n * k);
}

[[maybe_unused]] const bool kRegistered = [] {
  for (const Product& p : kProducts) {
    benchmark::RegisterBenchmark((std::string("BM_Product/") + p.name).c_str(), BM_Product, p)
        ->Arg(256)
        ->Arg(7680)
        ->Unit(benchmark::kMicrosecond)
        ->UseRealTime();
  }
  return true;
}();

}  // namespace
}  // namespace apb::nn::bench
