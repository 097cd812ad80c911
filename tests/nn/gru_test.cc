#include "nn/gru.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "common/expect_error.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::Dot;
using testing::ExpectGradient;
using testing::RandomMatrix;

struct Net {
  ParamSet params;
  Gru gru;
  Net(int64_t in, int64_t hidden) : gru(params, "gru", in, hidden, params.AddGroup("g")) {
    params.Allocate();
  }
};

std::vector<float> Fill(int64_t n, double (*f)(int64_t)) {
  std::vector<float> v(n);
  for (int64_t i = 0; i < n; ++i) v[i] = static_cast<float>(f(i));
  return v;
}

// The case of tests/nn/gru_reference.py: numbers printed once by Debian's PyTorch 1.13
// nn.GRUCell in double and pasted here.
TEST(Gru, MatchesPyTorchGruCellAndItsGradients) {
  constexpr int64_t kIn = 2, kH = 3, kB = 2, kT = 3;
  Net net(kIn, kH);
  auto copy = [](const std::vector<float>& v, float* dst) { std::copy(v.begin(), v.end(), dst); };
  copy(Fill(3 * kH * kIn, [](int64_t i) { return 0.5 * std::sin(1.0 + i); }), net.gru.WeightIh());
  copy(Fill(3 * kH * kH, [](int64_t i) { return 0.5 * std::cos(0.5 + i); }), net.gru.WeightHh());
  copy(Fill(3 * kH, [](int64_t i) { return 0.2 * std::sin(2.0 + i); }), net.gru.BiasIh());
  copy(Fill(3 * kH, [](int64_t i) { return 0.2 * std::cos(3.0 + i); }), net.gru.BiasHh());
  std::vector<float> x = Fill(kT * kB * kIn, [](int64_t i) { return std::sin(0.7 * i + 0.3); });
  std::vector<float> h0 = Fill(kB * kH, [](int64_t i) { return 0.4 * std::cos(1.3 * i); });
  std::vector<float> c = Fill(kT * kB * kH, [](int64_t i) { return std::cos(0.9 * i + 0.1); });
  std::vector<float> keep(kT * kB, 1.0f);
  keep[2 * kB + 1] = 0.0f;
  GruCache cache = net.gru.MakeCache(kT, kB);
  const ConstMatrixView xv{x.data(), kT * kB, kIn}, h0v{h0.data(), kB, kH};
  net.gru.Forward(xv, kT, h0v, keep, cache);
  const std::vector<float> out = {
      0.497201509,  0.0294863597, -0.408055696, -0.0469924437, 0.2128772,   -0.266829467,
      0.135594178,  0.0241107251, -0.0960803474, -0.326872439, 0.0183943162, 0.0188087772,
      0.177034506,  -0.0763790223, -0.0582167131, 0.199467174, 0.074331873, -0.457034923};
  ConstMatrixView y = net.gru.Output(cache, kT * kB);
  for (int64_t i = 0; i < kT * kB * kH; ++i) EXPECT_NEAR(y.data[i], out[i], 2e-6) << "out " << i;

  RowMatrix d_x(kT * kB, kIn), d_h0(kB, kH);
  MatrixView d_xv = View(d_x), d_h0v = View(d_h0);
  net.params.ZeroGrad();
  net.gru.Backward(xv, kT, {c.data(), kT * kB, kH}, keep, 0, cache, 1.0f, true, &d_xv, &d_h0v);
  auto expect = [](const float* got, const std::vector<float>& want, const char* what) {
    for (size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(got[i], want[i], 2e-6) << what << i;
  };
  expect(d_x.data(),
         {0.26195026, 0.0276255233, -0.0175725363, 0.190927091, 0.11510364, 0.0739547166,
          -0.1978341, -0.0107025368, -0.107685427, -0.244290958, 0.166337296, 0.186483083},
         "d_x ");
  expect(d_h0.data(),
         {0.955949691, 0.988408437, -0.00379368341, -0.764825834, -0.630058462, -0.212410578},
         "d_h0 ");
  const ParamSet& p = net.params;
  expect(p.Grad(p.FindTensor("gru.weight_ih")),
         {0.00911336535, 0.00176010672, -0.00646478055, -0.0261313565, 0.001138046,
          -0.00651663244, 0.143233055, -0.0320790507, 0.136490762, 0.183618898, -0.452896691,
          -0.313508366, 0.179941919, 0.13296472, -0.336527257, 0.127009805, -0.430712256,
          -0.392388004},
         "d_weight_ih ");
  expect(p.Grad(p.FindTensor("gru.weight_hh")),
         {0.00230502781, 0.00473690404, -0.00098921877, -0.0588993769, 0.000841648681,
          0.0453834451, 0.0136684509, 0.00071446296, -0.010617653, -0.0416289426, 0.0251112564,
          0.0739400152, 0.0353729627, -0.00979649084, 0.00447857387, -0.0403605873,
          -0.00106802546, -0.042057568, 0.280461314, -0.00447854742, -0.238754514, 0.333889655,
          -0.0725095297, -0.264115203, 0.225694335, -0.0144032943, -0.158902333},
         "d_weight_hh ");
  expect(p.Grad(p.FindTensor("gru.bias_ih")),
         {0.0321450445, -0.0756018488, 0.0300373504, 0.112714744, 0.041339487, -0.333842927,
          0.494571333, 0.311310459, 0.397495171},
         "d_bias_ih ");
  expect(p.Grad(p.FindTensor("gru.bias_hh")),
         {0.0321450445, -0.0756018488, 0.0300373504, 0.112714744, 0.041339487, -0.333842927,
          0.362442181, -0.0144789854, 0.325501445},
         "d_bias_hh ");
}

// A random case: 5 steps of 3 sequences, one reset, weights large enough to saturate nothing.
struct Case {
  static constexpr int64_t kIn = 4, kH = 6, kB = 3, kT = 5;
  Net net{kIn, kH};
  Rng rng{7};
  RowMatrix x = RandomMatrix(kT * kB, kIn, rng);
  RowMatrix h0 = RandomMatrix(kB, kH, rng, 0.5);
  RowMatrix c = RandomMatrix(kT * kB, kH, rng);
  std::vector<float> keep = std::vector<float>(kT * kB, 1.0f);
  GruCache cache = net.gru.MakeCache(kT, kB);
  Case() {
    net.gru.InitPyTorchDefault(rng);
    for (float& v : net.params.values()) v *= 2.0f;
    keep[3 * kB + 2] = 0.0f;  // sequence 2 restarts at step 3
  }
  double Loss() {
    net.gru.Forward(View(x), kT, View(h0), keep, cache);
    return Dot(net.gru.Output(cache, kT * kB), c);
  }
  void Backward(int64_t truncate, RowMatrix& d_x, RowMatrix& d_h0) {
    d_x.resize(kT * kB, kIn);
    d_h0.resize(kB, kH);
    MatrixView dx = View(d_x), dh = View(d_h0);
    Loss();
    net.params.ZeroGrad();
    net.gru.Backward(View(x), kT, View(c), keep, truncate, cache, 1.0f, true, &dx, &dh);
  }
};

TEST(Gru, GradientsMatchFiniteDifferences) {
  Case k;
  RowMatrix d_x, d_h0;
  k.Backward(0, d_x, d_h0);
  std::vector<float> grads(k.net.params.grads().begin(), k.net.params.grads().end());
  testing::GradCheck opt;
  auto loss = [&] { return k.Loss(); };
  ExpectGradient({k.x.data(), size_t(k.x.size())}, {d_x.data(), size_t(d_x.size())}, loss, opt,
                 "d_x");
  ExpectGradient({k.h0.data(), size_t(k.h0.size())}, {d_h0.data(), size_t(d_h0.size())}, loss,
                 opt, "d_h0");
  for (const TensorInfo& t : k.net.params.tensors()) {
    ExpectGradient(k.net.params.values().subspan(t.offset, t.size),
                   std::span<const float>(grads).subspan(t.offset, t.size), loss, opt,
                   t.name.c_str());
  }
}

// Truncated BPTT equals chunks run as separate sequences from their (constant) start states.
TEST(Gru, TruncationEqualsIndependentChunks) {
  Case k;
  constexpr int64_t kL = 2;
  RowMatrix d_x, d_h0;
  k.Backward(kL, d_x, d_h0);
  std::vector<float> grads(k.net.params.grads().begin(), k.net.params.grads().end());
  const RowMatrix states = Eigen::Map<const RowMatrix>(k.cache.h.data(), k.kT * k.kB, k.kH);

  Net chunk_net(k.kIn, k.kH);
  CopyParams(k.net.params, chunk_net.params);
  GruCache cache = chunk_net.gru.MakeCache(kL, k.kB);
  RowMatrix want_dx(k.kT * k.kB, k.kIn), want_dh0(k.kB, k.kH);
  for (int64_t t0 = 0; t0 < k.kT; t0 += kL) {
    const int64_t n = std::min(kL, k.kT - t0), rows = n * k.kB;
    RowMatrix start = t0 == 0 ? k.h0 : RowMatrix(states.middleRows((t0 - 1) * k.kB, k.kB));
    std::span<const float> keep(k.keep.data() + t0 * k.kB, rows);
    const ConstMatrixView x{k.x.data() + t0 * k.kB * k.kIn, rows, k.kIn};
    chunk_net.gru.Forward(x, n, View(start), keep, cache);
    MatrixView dx{want_dx.data() + t0 * k.kB * k.kIn, rows, k.kIn}, dh = View(want_dh0);
    chunk_net.gru.Backward(x, n, {k.c.data() + t0 * k.kB * k.kH, rows, k.kH}, keep, 0, cache,
                           1.0f, true, &dx, t0 == 0 ? &dh : nullptr);
  }
  testing::ExpectNear(View(d_x), View(want_dx), 1e-5, "d_x");
  testing::ExpectNear(View(d_h0), View(want_dh0), 1e-5, "d_h0");
  const auto got = std::span<const float>(grads);
  const auto want = chunk_net.params.grads();
  for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], want[i], 1e-5) << i;
  RowMatrix full_dx, full_dh0;
  k.Backward(0, full_dx, full_dh0);
  EXPECT_GT((full_dx - d_x).cwiseAbs().maxCoeff(), 1e-4) << "truncation changed nothing";
}

TEST(Gru, StepChainGivesTheSequenceForwardBits) {
  Case k;
  k.Loss();
  GruCache step_cache = k.net.gru.MakeCache(1, k.kB);
  RowMatrix h = k.h0, x_t(k.kB, k.kIn);
  for (int64_t t = 0; t < k.kT; ++t) {
    x_t = k.x.middleRows(t * k.kB, k.kB);
    k.net.gru.Step(View(x_t), std::span<const float>(k.keep).subspan(t * k.kB, k.kB), View(h),
                   step_cache);
    const float* want = k.cache.h.row(t * k.kB).data();
    ASSERT_TRUE(testing::BitEqual({h.data(), size_t(h.size())}, {want, size_t(h.size())}))
        << "step " << t;
  }
}

TEST(Gru, ResetStartsFromTheZeroStateAndStopsTheGradient) {
  Case k;
  k.Loss();
  // sequence 2 from step 3 on equals a fresh run of its last two inputs from h = 0
  Net fresh(k.kIn, k.kH);
  CopyParams(k.net.params, fresh.params);
  GruCache cache = fresh.gru.MakeCache(2, 1);
  RowMatrix x(2, k.kIn), zero = RowMatrix::Zero(1, k.kH);
  x.row(0) = k.x.row(3 * k.kB + 2);
  x.row(1) = k.x.row(4 * k.kB + 2);
  fresh.gru.Forward(View(x), 2, View(zero), {}, cache);
  for (int64_t t = 3; t < 5; ++t)
    for (int64_t j = 0; j < k.kH; ++j)
      EXPECT_NEAR(k.cache.h(t * k.kB + 2, j), cache.h(t - 3, j), 1e-6);
  // the loss on sequence 2's steps 3-4 sends nothing to its earlier inputs or h0
  k.c.setZero();
  k.c.row(3 * k.kB + 2).setOnes();
  k.c.row(4 * k.kB + 2).setOnes();
  RowMatrix d_x, d_h0;
  k.Backward(0, d_x, d_h0);
  EXPECT_EQ(d_h0.row(2).cwiseAbs().maxCoeff(), 0.0f);
  for (int64_t t = 0; t < 3; ++t) EXPECT_EQ(d_x.row(t * k.kB + 2).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_GT(d_x.row(3 * k.kB + 2).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(Gru, SameBitsOnOneAndTwoThreads) {
  constexpr int64_t kIn = 64, kH = 128, kB = 40, kT = 6;
  auto run = [&](int threads) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    Net net(kIn, kH);
    Rng rng(3);
    net.gru.InitOrthogonal(rng);
    RowMatrix x = RandomMatrix(kT * kB, kIn, rng), h0 = RandomMatrix(kB, kH, rng);
    RowMatrix c = RandomMatrix(kT * kB, kH, rng), d_x(kT * kB, kIn);
    GruCache cache = net.gru.MakeCache(kT, kB);
    net.gru.Forward(View(x), kT, View(h0), {}, cache);
    MatrixView dx = View(d_x);
    net.gru.Backward(View(x), kT, View(c), {}, 4, cache, 0.5f, true, &dx, nullptr);
    std::vector<float> all(cache.h.data(), cache.h.data() + cache.h.size());
    all.insert(all.end(), d_x.data(), d_x.data() + d_x.size());
    all.insert(all.end(), net.params.grads().begin(), net.params.grads().end());
    return all;
  };
  EXPECT_TRUE(testing::BitEqual(run(1), run(2)));
}

TEST(Gru, OrthogonalInitIsOrthogonalWithZeroBias) {
  Net net(5, 4);  // weight_ih (12 x 5): orthonormal columns; weight_hh (12 x 4) too
  Rng rng(1);
  net.gru.InitOrthogonal(rng);
  Eigen::Map<RowMatrix> w_ih(net.gru.WeightIh(), 12, 5);
  EXPECT_TRUE((w_ih.transpose() * w_ih).isApprox(Eigen::MatrixXf::Identity(5, 5), 1e-5));
  RowMatrix wide(3, 7);  // rows < cols: orthonormal rows
  InitOrthogonalMatrix(3, 7, 2.0f, rng, wide.data());
  EXPECT_TRUE((wide * wide.transpose()).isApprox(4.0f * Eigen::MatrixXf::Identity(3, 3), 1e-5));
  for (int i = 0; i < 12; ++i) EXPECT_EQ(net.gru.BiasHh()[i], 0.0f);
}

TEST(Gru, BadShapesNameTheArgument) {
  Case k;
  apb::testing::ExpectErrorMentions(
      [&] {
        std::vector<float> bad(4, 1.0f);
        k.net.gru.Forward(View(k.x), k.kT, View(k.h0), bad, k.cache);
      },
      "keep mask");
  apb::testing::ExpectErrorMentions(
      [&] { k.net.gru.Forward(View(k.x), k.kT + 1, View(k.h0), {}, k.cache); }, "cache");
  apb::testing::ExpectErrorMentions(
      [&] { k.net.gru.Forward(View(k.c), k.kT, View(k.h0), {}, k.cache); }, "Gru x");
}

}  // namespace
}  // namespace apb::nn
