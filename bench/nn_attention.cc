// GFLOP/s of Meta-DT's attention block (GEMM flops only; softmax and residuals are timed but
// not counted), next to BM_LargeGemmTiled of the same binary. Arguments: sequences, threads.
// One 128-wide single-head causal attention block over sequences of 60 tokens: the QKV
// projection (rows x 128)(128 x 384), per sequence Q K^T (60 x 128)(128 x 60), the softmax,
// A V (60 x 60)(60 x 128), the output projection and an MLP 128 -> 512 -> 128 (ReLU), with
// residuals; forward, and forward + backward with weight gradients. A minimal stand-in (no nn
// layer exists for it yet), there to time the products in their callers' transpositions.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "nn/gemm.h"
#include "nn_bench.h"

namespace apb::nn::bench {
namespace {

constexpr Trans N = Trans::kNo, T = Trans::kYes;
constexpr int64_t kTokens = 60, kWidth = 128, kQkv = 3 * kWidth, kHidden = 512;

struct AttentionBlock {
  int64_t seqs, rows;
  float scale = 1.0f / std::sqrt(float(kWidth));
  RowMatrix x, w_qkv, w_o, w1, w2;   // (rows x 128); (384 | 128 | 512 | 128 x in)
  RowMatrix qkv, p, o, y, hid, out;  // (rows x 384), (rows x 60), (rows x 128) x2, x 512, x 128
  RowMatrix d_out, d_hid, d_y, d_o, d_p, d_qkv, d_x, d_w_qkv, d_w_o, d_w1, d_w2;

  explicit AttentionBlock(int64_t s)
      : seqs(s),
        rows(s * kTokens),
        x(Random(rows, kWidth, 1)),
        w_qkv(0.1 * Random(kQkv, kWidth, 2)),
        w_o(0.1 * Random(kWidth, kWidth, 3)),
        w1(0.1 * Random(kHidden, kWidth, 4)),
        w2(0.1 * Random(kWidth, kHidden, 5)),
        qkv(rows, kQkv),
        p(rows, kTokens),
        o(rows, kWidth),
        y(rows, kWidth),
        hid(rows, kHidden),
        out(rows, kWidth),
        d_out(Random(rows, kWidth, 6)),
        d_hid(rows, kHidden),
        d_y(rows, kWidth),
        d_o(rows, kWidth),
        d_p(rows, kTokens),
        d_qkv(rows, kQkv),
        d_x(rows, kWidth),
        d_w_qkv(RowMatrix::Zero(kQkv, kWidth)),
        d_w_o(RowMatrix::Zero(kWidth, kWidth)),
        d_w1(RowMatrix::Zero(kHidden, kWidth)),
        d_w2(RowMatrix::Zero(kWidth, kHidden)) {}

  // y (rows x out) = x (rows x in) w^T, one GEMM over all rows
  void Linear(const RowMatrix& in, const RowMatrix& w, RowMatrix& result) const {
    Gemm(N, T, rows, w.rows(), w.cols(), 1.0f, in.data(), in.cols(), w.data(), w.cols(), 0.0f,
         result.data(), result.cols(), Exec::kParallel);
  }
  // d_in (rows x in) = d_result w (+ d_in if accumulate); d_w += d_result^T in
  void LinearBackward(const RowMatrix& in, const RowMatrix& w, const RowMatrix& d_result,
                      RowMatrix& d_in, bool accumulate, RowMatrix& d_w) const {
    Gemm(N, N, rows, w.cols(), w.rows(), 1.0f, d_result.data(), d_result.cols(), w.data(), w.cols(),
         accumulate ? 1.0f : 0.0f, d_in.data(), d_in.cols(), Exec::kParallel);
    Gemm(T, N, w.rows(), w.cols(), rows, 1.0f, d_result.data(), d_result.cols(), in.data(),
         in.cols(), 1.0f, d_w.data(), d_w.cols(), Exec::kParallel);
  }

  void Forward() {
    Linear(x, w_qkv, qkv);
    tbb::parallel_for(int64_t{0}, seqs, [&](int64_t s) {
      const float* q = qkv.data() + s * kTokens * kQkv;  // k at q + 128, v at q + 256
      float* ps = p.data() + s * kTokens * kTokens;
      Gemm(N, T, kTokens, kTokens, kWidth, scale, q, kQkv, q + kWidth, kQkv, 0.0f, ps, kTokens,
           Exec::kSerial);
      for (int64_t i = 0; i < kTokens; ++i) {  // causal softmax of row i over tokens 0..i
        float* row = ps + i * kTokens;
        const float top = *std::max_element(row, row + i + 1);
        float sum = 0.0f;
        for (int64_t j = 0; j <= i; ++j) sum += row[j] = std::exp(row[j] - top);
        for (int64_t j = 0; j < kTokens; ++j) row[j] = j <= i ? row[j] / sum : 0.0f;
      }
      Gemm(N, N, kTokens, kWidth, kTokens, 1.0f, ps, kTokens, q + 2 * kWidth, kQkv, 0.0f,
           o.data() + s * kTokens * kWidth, kWidth, Exec::kSerial);
    });
    Linear(o, w_o, y);
    y += x;
    Linear(y, w1, hid);
    hid = hid.cwiseMax(0.0f);
    Linear(hid, w2, out);
    out += y;
  }

  void Backward() {
    LinearBackward(hid, w2, d_out, d_hid, false, d_w2);
    d_hid = (hid.array() > 0.0f).select(d_hid, 0.0f);
    d_y = d_out;  // the residual
    LinearBackward(y, w1, d_hid, d_y, true, d_w1);
    LinearBackward(o, w_o, d_y, d_o, false, d_w_o);
    tbb::parallel_for(int64_t{0}, seqs, [&](int64_t s) {
      const float* q = qkv.data() + s * kTokens * kQkv;
      const float* ps = p.data() + s * kTokens * kTokens;
      const float* dos = d_o.data() + s * kTokens * kWidth;
      float* dps = d_p.data() + s * kTokens * kTokens;
      float* dq = d_qkv.data() + s * kTokens * kQkv;
      Gemm(N, T, kTokens, kTokens, kWidth, 1.0f, dos, kWidth, q + 2 * kWidth, kQkv, 0.0f, dps,
           kTokens, Exec::kSerial);  // dP = dO V^T
      Gemm(T, N, kTokens, kWidth, kTokens, 1.0f, ps, kTokens, dos, kWidth, 0.0f, dq + 2 * kWidth,
           kQkv, Exec::kSerial);               // dV = P^T dO
      for (int64_t i = 0; i < kTokens; ++i) {  // dS = P .* (dP - <P, dP>), in place
        float dot = 0.0f;
        for (int64_t j = 0; j < kTokens; ++j) dot += ps[i * kTokens + j] * dps[i * kTokens + j];
        for (int64_t j = 0; j < kTokens; ++j)
          dps[i * kTokens + j] = ps[i * kTokens + j] * (dps[i * kTokens + j] - dot);
      }
      Gemm(N, N, kTokens, kWidth, kTokens, scale, dps, kTokens, q + kWidth, kQkv, 0.0f, dq, kQkv,
           Exec::kSerial);  // dQ = scale dS K
      Gemm(T, N, kTokens, kWidth, kTokens, scale, dps, kTokens, q, kQkv, 0.0f, dq + kWidth, kQkv,
           Exec::kSerial);  // dK = scale dS^T Q
    });
    d_x = d_y;  // the residual
    LinearBackward(x, w_qkv, d_qkv, d_x, true, d_w_qkv);
  }

  double ForwardFlops() const {
    const double projections = 2.0 * rows * kWidth * (kQkv + kWidth + 2 * kHidden);
    return projections + seqs * 2 * (2.0 * kTokens * kTokens * kWidth);
  }
};

void BM_AttentionBlock(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  AttentionBlock block(state.range(0));
  for (auto _ : state) {
    block.Forward();
    benchmark::DoNotOptimize(block.out.data());
  }
  SetFlops(state, block.ForwardFlops());
}

void BM_AttentionBlockTrain(benchmark::State& state) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, state.range(1));
  AttentionBlock block(state.range(0));
  for (auto _ : state) {
    block.Forward();
    block.Backward();
    benchmark::DoNotOptimize(block.d_w_qkv.data());
  }
  SetFlops(state, 3 * block.ForwardFlops());
}

BENCHMARK(BM_AttentionBlock)
    ->ArgsProduct({{64}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_AttentionBlockTrain)
    ->ArgsProduct({{64}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace apb::nn::bench
