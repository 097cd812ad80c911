// GFLOP/s of single nn::Gemm calls with the shapes the TD3/APB networks use (obs 17, act 6,
// 256-256 layers, batch `rows`), one thread, each with the trans flags of its caller
// (affine.cc: forward X W^T = NT, input gradient dY W = NN, weight gradient dY^T X = TN).
// Compare with BM_LargeGemmTiled of the same binary.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <string>

#include "nn/gemm.h"
#include "nn_bench.h"

namespace apb::nn::bench {
namespace {

struct Product {
  const char* name;
  Trans ta, tb;
  int64_t m, n, k;  // 0 stands for the batch's row count
};

constexpr Trans N = Trans::kNo, T = Trans::kYes;
constexpr Product kProducts[] = {
    {"wide_fwd_256x256", N, T, 0, 256, 256},  // a 256 -> 256 layer, for reference
    {"wide_dw_256x256", T, N, 256, 256, 0},
    {"act_fwd_n6", N, T, 0, 6, 256},  // action layer 256 -> 6
    {"act_dw_m6", T, N, 6, 256, 0},
    {"act_dx_k6", N, N, 0, 256, 6},
    {"q_fwd_n1", N, T, 0, 1, 256},  // Q head 256 -> 1
    {"q_dw_m1", T, N, 1, 256, 0},
    {"q_dx_k1", N, N, 0, 256, 1},
    {"critic_in_fwd_k23", N, T, 0, 256, 23},  // critic input layer 23 -> 256
    {"critic_in_dw_n23", T, N, 256, 23, 0},
    {"critic_in_dx_n23", N, N, 0, 23, 256},
    {"actor_in_dw_n17", T, N, 256, 17, 0},  // backbone input layer 17 -> 256
    {"actor_in_dx_n17", N, N, 0, 17, 256},
    {"adapter17_fwd", N, T, 0, 17, 17},  // adapter g 17 -> 17
    {"adapter17_dx", N, N, 0, 17, 17},
    {"adapter17_dw", T, N, 17, 17, 0},
    {"adapter6_fwd", N, T, 0, 6, 6},  // adapter h 6 -> 6
    {"adapter6_dw", T, N, 6, 6, 0},
};

void BM_Product(benchmark::State& state, Product p) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, 1);
  const int64_t rows = state.range(0);
  const int64_t m = p.m ? p.m : rows, n = p.n ? p.n : rows, k = p.k ? p.k : rows;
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
