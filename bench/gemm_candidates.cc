// The GEMM candidates of issue 14 side by side, one thread each: nn::Gemm, BLIS (bli_sgemm,
// general strides, so row-major directly) and libxsmm (JIT kernels from libxsmm_smmdispatch,
// column-major: C^T = op(B)^T op(A)^T), on the TD3 networks' products (nn_product_shapes.h)
// and a 2048^3 square. Rows a library cannot serve report an error instead of a time.
// Built only where Debian's libblis-dev and libxsmm-dev are installed (bench/nn.cmake): a
// measurement of the alternatives, not a dependency.
//   build/bench/bench_gemm_candidates --benchmark_min_time=0.5
#include <benchmark/benchmark.h>
#include <blis.h>
#include <libxsmm.h>
#include <tbb/global_control.h>

#include <string>

#include "common/cpu_info.h"
#include "nn/gemm.h"
#include "nn_bench.h"
#include "nn_product_shapes.h"

namespace apb::nn::bench {
namespace {

enum class Library { kApb, kBlis, kXsmm };

struct Operands {
  int64_t m, n, k;
  RowMatrix a, b, c;
  float beta;
  Operands(const Product& p, int64_t rows) {
    ProductShape(p, rows, m, n, k);
    a = p.ta == N ? Random(m, k, 1) : Random(k, m, 1);
    b = p.tb == N ? Random(k, n, 2) : Random(n, k, 2);
    c = Random(m, n, 3);
    beta = p.ta == T ? 1.0f : 0.0f;  // weight gradients accumulate
  }
};

void BM_Candidate(benchmark::State& state, Product p, Library lib) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, 1);
  Operands o(p, state.range(0));
  const float alpha = 1.0f;
  if (lib == Library::kApb) {
    for (auto _ : state) {
      Gemm(p.ta, p.tb, o.m, o.n, o.k, alpha, o.a.data(), o.a.cols(), o.b.data(), o.b.cols(), o.beta,
           o.c.data(), o.c.cols(), Exec::kSerial);
      benchmark::DoNotOptimize(o.c.data());
    }
  } else if (lib == Library::kBlis) {
    const trans_t ta = p.ta == T ? BLIS_TRANSPOSE : BLIS_NO_TRANSPOSE;
    const trans_t tb = p.tb == T ? BLIS_TRANSPOSE : BLIS_NO_TRANSPOSE;
    float beta = o.beta, a1 = alpha;
    for (auto _ : state) {
      bli_sgemm(ta, tb, o.m, o.n, o.k, &a1, o.a.data(), o.a.cols(), 1, o.b.data(), o.b.cols(), 1,
                &beta, o.c.data(), o.c.cols(), 1);
      benchmark::DoNotOptimize(o.c.data());
    }
  } else {
    // column-major C^T (n x m) = op(B)^T (n x k) op(A)^T (k x m)
    const int flags =
        (p.tb == T ? LIBXSMM_GEMM_FLAG_TRANS_A : 0) | (p.ta == T ? LIBXSMM_GEMM_FLAG_TRANS_B : 0);
    const libxsmm_blasint lda = o.b.cols(), ldb = o.a.cols(), ldc = o.c.cols();
    const libxsmm_smmfunction kernel =
        libxsmm_smmdispatch(o.n, o.m, o.k, &lda, &ldb, &ldc, &alpha, &o.beta, &flags, nullptr);
    if (kernel == nullptr) {
      state.SkipWithError("libxsmm: no JIT kernel for this shape / transposition");
      return;
    }
    for (auto _ : state) {
      kernel(o.b.data(), o.a.data(), o.c.data());
      benchmark::DoNotOptimize(o.c.data());
    }
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2e-9 * o.m * o.n * o.k, benchmark::Counter::kIsIterationInvariantRate);
}

constexpr Product kSquare{"square", N, N, 0, 0, 0};

[[maybe_unused]] const bool kRegistered = [] {
  const std::pair<const char*, Library> libs[] = {
      {"apb", Library::kApb}, {"blis", Library::kBlis}, {"libxsmm", Library::kXsmm}};
  for (const Product& p : kProducts)
    for (const auto& [name, lib] : libs)
      benchmark::RegisterBenchmark((std::string("BM_") + name + "/" + p.name).c_str(), BM_Candidate,
                                   p, lib)
          ->Arg(256)
          ->Arg(7680)
          ->Unit(benchmark::kMicrosecond)
          ->UseRealTime();
  for (const auto& [name, lib] : libs)
    benchmark::RegisterBenchmark((std::string("BM_") + name + "/square").c_str(), BM_Candidate,
                                 kSquare, lib)
        ->Arg(256)
        ->Arg(2048)
        ->Unit(benchmark::kMicrosecond)
        ->UseRealTime();
  return true;
}();

}  // namespace
}  // namespace apb::nn::bench

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  bli_thread_set_num_threads(1);
  libxsmm_init();
  benchmark::AddCustomContext("cpu", apb::CpuModel());
  benchmark::AddCustomContext("gemm", apb::nn::GemmKernelName());
  benchmark::AddCustomContext("blis", bli_arch_string(bli_arch_query_id()));
  benchmark::AddCustomContext("libxsmm", libxsmm_get_target_arch());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  libxsmm_finalize();
  return 0;
}
