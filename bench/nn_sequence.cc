// GFLOP/s of the sequence models' GEMM shapes (GEMM flops only; the elementwise work is timed
// but not counted), next to BM_LargeGemmTiled of the same binary. Arguments: batch, threads.
//  - VariBAD: one step of a GRU of width 128 over a batch of sequences, input 64 (its state,
//    action and reward embeddings): (B x 64)(64 x 384) and (B x 128)(128 x 384) and the gates;
//    for training also the step's backward (input, hidden and weight gradients).
// The attention block of Meta-DT: nn_attention.cc. A minimal stand-in for the layer (no nn
// layer exists for it yet), there to time the products in their callers' transpositions.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "nn/gemm.h"
#include "nn_bench.h"

namespace apb::nn::bench {
namespace {

constexpr Trans N = Trans::kNo, T = Trans::kYes;

// ---- VariBAD: one GRU step (gates r, z, n as in PyTorch's GRUCell) ----
constexpr int64_t kGruIn = 64, kGruWidth = 128, kGates = 3 * kGruWidth;

struct GruStep {
  int64_t batch;
  RowMatrix x, h, w_ih, w_hh;         // (B x in), (B x 128), (384 x in), (384 x 128)
  Eigen::RowVectorXf b_ih, b_hh;      // (384) each
  RowMatrix gx, gh, r, z, n, h_next;  // (B x 384), (B x 384), (B x 128) each
  RowMatrix d_h_next, d_gx, d_gh, d_x, d_h, d_w_ih, d_w_hh;  // shaped as what they differentiate

  explicit GruStep(int64_t b)
      : batch(b),
        x(Random(b, kGruIn, 1)),
        h(Random(b, kGruWidth, 2)),
        w_ih(0.1 * Random(kGates, kGruIn, 3)),
        w_hh(0.1 * Random(kGates, kGruWidth, 4)),
        b_ih(Random(1, kGates, 5)),
        b_hh(Random(1, kGates, 6)),
        gx(b, kGates),
        gh(b, kGates),
        r(b, kGruWidth),
        z(b, kGruWidth),
        n(b, kGruWidth),
        h_next(b, kGruWidth),
        d_h_next(Random(b, kGruWidth, 7)),
        d_gx(b, kGates),
        d_gh(b, kGates),
        d_x(b, kGruIn),
        d_h(b, kGruWidth),
        d_w_ih(RowMatrix::Zero(kGates, kGruIn)),
        d_w_hh(RowMatrix::Zero(kGates, kGruWidth)) {}

  // columns [g * 128, (g + 1) * 128) of a (B x 384) matrix: gate g (r, z, n)
  static auto Gate(RowMatrix& m, int g) { return m.middleCols(g * kGruWidth, kGruWidth).array(); }
  static auto Bias(const Eigen::RowVectorXf& b, int g) {
    return b.segment(g * kGruWidth, kGruWidth).array();
  }

  void Forward() {
    Gemm(N, T, batch, kGates, kGruIn, 1.0f, x.data(), kGruIn, w_ih.data(), kGruIn, 0.0f, gx.data(),
         kGates, Exec::kParallel);
    Gemm(N, T, batch, kGates, kGruWidth, 1.0f, h.data(), kGruWidth, w_hh.data(), kGruWidth, 0.0f,
         gh.data(), kGates, Exec::kParallel);
    // Eigen's vectorised logistic and tanh, as the nn activations use
    for (int g = 0; g < 3; ++g) Gate(gh, g).rowwise() += Bias(b_hh, g);  // gh holds W h + b
    for (int g = 0; g < 3; ++g) Gate(gx, g).rowwise() += Bias(b_ih, g);
    r.array() = (Gate(gx, 0) + Gate(gh, 0)).logistic();
    z.array() = (Gate(gx, 1) + Gate(gh, 1)).logistic();
    n.array() = (Gate(gx, 2) + r.array() * Gate(gh, 2)).tanh();
    h_next.array() = (1.0f - z.array()) * n.array() + z.array() * h.array();
  }

  void Backward() {
    const auto dh = d_h_next.array(), ra = r.array(), za = z.array(), na = n.array();
    Gate(d_gx, 2) = dh * (1.0f - za) * (1.0f - na * na);  // d n_pre
    Gate(d_gx, 1) = dh * (h.array() - na) * za * (1.0f - za);
    Gate(d_gx, 0) = Gate(d_gx, 2) * Gate(gh, 2) * ra * (1.0f - ra);
    Gate(d_gh, 0) = Gate(d_gx, 0);
    Gate(d_gh, 1) = Gate(d_gx, 1);
    Gate(d_gh, 2) = Gate(d_gx, 2) * ra;
    d_h.array() = dh * za;
    Gemm(N, N, batch, kGruIn, kGates, 1.0f, d_gx.data(), kGates, w_ih.data(), kGruIn, 0.0f,
         d_x.data(), kGruIn, Exec::kParallel);
    Gemm(N, N, batch, kGruWidth, kGates, 1.0f, d_gh.data(), kGates, w_hh.data(), kGruWidth, 1.0f,
         d_h.data(), kGruWidth, Exec::kParallel);
    Gemm(T, N, kGates, kGruIn, batch, 1.0f, d_gx.data(), kGates, x.data(), kGruIn, 1.0f,
         d_w_ih.data(), kGruIn, Exec::kParallel);
    Gemm(T, N, kGates, kGruWidth, batch, 1.0f, d_gh.data(), kGates, h.data(), kGruWidth, 1.0f,
         d_w_hh.data(), kGruWidth, Exec::kParallel);
  }

  double ForwardFlops() const { return 2.0 * batch * kGates * (kGruIn + kGruWidth); }
};

void BM_GruStep(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  GruStep gru(state.range(0));
  for (auto _ : state) {
    gru.Forward();
    benchmark::DoNotOptimize(gru.h_next.data());
  }
  SetFlops(state, gru.ForwardFlops());
}

void BM_GruStepTrain(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  GruStep gru(state.range(0));
  for (auto _ : state) {
    gru.Forward();
    gru.Backward();
    benchmark::DoNotOptimize(gru.d_w_hh.data());
  }
  SetFlops(state, 3 * gru.ForwardFlops());
}

BENCHMARK(BM_GruStep)
    ->ArgsProduct({{16, 64, 400}, {1, 2}})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_GruStepTrain)
    ->ArgsProduct({{16, 64, 400}, {1, 2}})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

}  // namespace
}  // namespace apb::nn::bench
