#include "nn/mlp.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <span>
#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

struct MlpCase { int tasks; Activation act; };

class MlpGradTest : public ::testing::TestWithParam<MlpCase> {};

TEST_P(MlpGradTest, BackwardMatchesFiniteDifferences) {
  const auto [tasks, act] = GetParam();
  const int64_t rows_per_task = 3;
  const int64_t rows = tasks * rows_per_task;
  ParamSet params;
  const int group = params.AddGroup("net");
  Mlp mlp(params, "m", tasks, {5, 7, 6, 2}, act, Activation::kTanh, group);
  params.Allocate();
  Rng rng(31);
  for (int k = 0; k < tasks; ++k) mlp.InitFanInUniform(k, rng);
  MlpCache cache = mlp.MakeCache(rows + 2);  // capacity above the row count
  RowMatrix x = RandomMatrix(rows, 5, rng), c = RandomMatrix(rows, 2, rng);
  RowMatrix dx(rows, 5);
  MatrixView dx_view = View(dx);
  auto loss = [&] {
    mlp.Forward(View(x), rows_per_task, cache);
    return testing::Dot(mlp.Output(cache, rows), c);
  };
  loss();
  mlp.Backward(View(x), View(c), rows_per_task, cache, 1.0f, true, &dx_view);
  testing::ExpectGradient(params.values(), params.grads(), loss, {}, "params");
  testing::ExpectGradient({x.data(), size_t(x.size())}, {dx.data(), size_t(dx.size())}, loss, {},
                          "d_x");
}

INSTANTIATE_TEST_SUITE_P(Cases, MlpGradTest,
                         ::testing::Values(MlpCase{1, Activation::kTanh},
                                           MlpCase{1, Activation::kRelu},
                                           MlpCase{3, Activation::kTanh},
                                           MlpCase{3, Activation::kRelu}));

// The shared backbone: one GEMM per layer over every task's rows equals one pass per task.
TEST(Mlp, OneGemmBackboneEqualsSeparatePassesPerTask) {
  const int tasks = 5;
  const int64_t b = 200;  // not a multiple of the GEMM tile
  ParamSet params;
  const int group = params.AddGroup("backbone");
  Mlp f(params, "f", 1, {17, 256, 256, 6}, Activation::kRelu, Activation::kNone, group);
  params.Allocate();
  Rng rng(32);
  f.InitFanInUniform(0, rng);
  RowMatrix x = RandomMatrix(tasks * b, 17, rng), c = RandomMatrix(tasks * b, 6, rng);
  MlpCache all = f.MakeCache(tasks * b), one = f.MakeCache(b);
  RowMatrix dx_all(tasks * b, 17);
  MatrixView dx_all_view = View(dx_all);
  f.Forward(View(x), tasks * b, all);
  f.Backward(View(x), View(c), tasks * b, all, 1.0f / tasks, true, &dx_all_view);
  const std::vector<float> grad_all(params.grads().begin(), params.grads().end());
  params.ZeroGrad();
  for (int k = 0; k < tasks; ++k) {
    ConstMatrixView xk{x.data() + k * b * 17, b, 17}, ck{c.data() + k * b * 6, b, 6};
    RowMatrix dxk(b, 17);
    MatrixView dxk_view = View(dxk);
    f.Forward(xk, b, one);
    f.Backward(xk, ck, b, one, 1.0f / tasks, true, &dxk_view);
    testing::ExpectNear(f.Output(one, b), {all.out.back().data() + k * b * 6, b, 6}, 1e-5, "y");
    testing::ExpectNear(View(dxk), {dx_all.data() + k * b * 17, b, 17}, 1e-5, "d_x");
  }
  for (size_t i = 0; i < grad_all.size(); ++i)
    ASSERT_NEAR(grad_all[i], params.grads()[i], 1e-4 * (1 + std::abs(grad_all[i]))) << i;
}

// Same seed, same bits, on one or two threads, for the backbone and for per-task stacks.
TEST(Mlp, BitIdenticalOnOneAndTwoThreads) {
  for (int tasks : {1, 6}) {
    const int64_t rpt = tasks == 1 ? 600 : 64;
    std::vector<float> result[2];
    for (int threads : {1, 2}) {
      tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
      ParamSet params;
      const int group = params.AddGroup("net");
      Mlp m(params, "m", tasks, {23, 256, 256, 1}, Activation::kRelu, Activation::kNone, group);
      params.Allocate();
      Rng rng(33);
      for (int k = 0; k < tasks; ++k) m.InitFanInUniform(k, rng);
      RowMatrix x = RandomMatrix(tasks * rpt, 23, rng), c = RandomMatrix(tasks * rpt, 1, rng);
      RowMatrix dx(tasks * rpt, 23);
      MatrixView dxv = View(dx);
      MlpCache cache = m.MakeCache(tasks * rpt);
      m.Forward(View(x), rpt, cache);
      m.Backward(View(x), View(c), rpt, cache, 1.0f, true, &dxv);
      auto& r = result[threads - 1];
      r.assign(params.grads().begin(), params.grads().end());
      r.insert(r.end(), dx.data(), dx.data() + dx.size());
      ConstMatrixView y = m.Output(cache, tasks * rpt);
      r.insert(r.end(), y.data, y.data + y.rows);
    }
    EXPECT_TRUE(testing::BitEqual(result[0], result[1])) << "tasks " << tasks;
  }
}

// Regression: tasks running in parallel once wrote into overlapping slices of the shared
// scratch buffers (rows of different widths), so results depended on timing. Each task of a
// stacked Mlp must equal the same network run alone, on every repetition.
TEST(Mlp, ParallelTasksEqualEachTaskRunAlone) {
  const int tasks = 8;
  const int64_t rpt = 48;
  const std::vector<int64_t> dims = {23, 64, 64, 1};
  ParamSet params;
  Mlp m(params, "m", tasks, dims, Activation::kRelu, Activation::kNone, params.AddGroup("g"));
  params.Allocate();
  Rng rng(34);
  for (int k = 0; k < tasks; ++k) m.InitFanInUniform(k, rng);
  RowMatrix x = RandomMatrix(tasks * rpt, 23, rng), c = RandomMatrix(tasks * rpt, 1, rng);
  // oracle: task k alone, in a one-task network holding task k's weights
  std::vector<std::vector<std::vector<float>>> want(tasks);  // [task][layer] weight gradient
  for (int k = 0; k < tasks; ++k) {
    ParamSet p1;
    Mlp one(p1, "m", 1, dims, Activation::kRelu, Activation::kNone, p1.AddGroup("g"));
    p1.Allocate();
    for (int l = 0; l < one.num_layers(); ++l) {
      StackedAffine& dst = one.layer(l);
      const StackedAffine& src = m.layer(l);
      std::copy_n(src.Weight(k), dst.in_dim() * dst.out_dim(), dst.Weight(0));
      std::copy_n(src.Bias(k), dst.out_dim(), dst.Bias(0));
    }
    MlpCache cache = one.MakeCache(rpt);
    const ConstMatrixView xk{x.data() + k * rpt * 23, rpt, 23};
    const ConstMatrixView ck{c.data() + k * rpt, rpt, 1};
    one.Forward(xk, rpt, cache);
    one.Backward(xk, ck, rpt, cache, 1.0f, true, nullptr);
    for (int l = 0; l < one.num_layers(); ++l) {
      StackedAffine& layer = one.layer(l);
      want[k].emplace_back(layer.WeightGrad(0),
                           layer.WeightGrad(0) + layer.in_dim() * layer.out_dim());
    }
  }
  MlpCache cache = m.MakeCache(tasks * rpt);
  for (int rep = 0; rep < 20; ++rep) {
    params.ZeroGrad();
    m.Forward(View(x), rpt, cache);
    m.Backward(View(x), View(c), rpt, cache, 1.0f, true, nullptr);
    for (int k = 0; k < tasks; ++k) {
      for (int l = 0; l < m.num_layers(); ++l) {
        StackedAffine& layer = m.layer(l);
        ASSERT_TRUE(std::equal(want[k][l].begin(), want[k][l].end(), layer.WeightGrad(k)))
            << "rep " << rep << " task " << k << " layer " << l;
      }
    }
  }
}

// ---- functional forward/backward at a caller-owned parameter vector ----

struct FunctionalNet {
  ParamSet params;
  Mlp mlp;
  FunctionalNet(int tasks)
      : mlp(params, "pi", tasks, {5, 9, 7, 3}, Activation::kTanh, Activation::kNone,
            params.AddGroup("net")) {
    params.Allocate();
  }
};

std::vector<float> Snapshot(std::span<const float> s) { return {s.begin(), s.end()}; }

TEST(MlpFunctional, AtStoredValuesEqualsOrdinaryBitForBit) {
  for (int tasks : {1, 3}) {
    const int64_t rpt = 4, rows = tasks * rpt;
    FunctionalNet net(tasks);
    Rng rng(41);
    for (int k = 0; k < tasks; ++k) net.mlp.InitFanInUniform(k, rng);
    RowMatrix x = RandomMatrix(rows, 5, rng), c = RandomMatrix(rows, 3, rng);
    RowMatrix dx_a(rows, 5), dx_b(rows, 5);
    MatrixView dxa = View(dx_a), dxb = View(dx_b);
    MlpCache a = net.mlp.MakeCache(rows), b = net.mlp.MakeCache(rows);
    net.mlp.Forward(View(x), rpt, a);
    net.mlp.Backward(View(x), View(c), rpt, a, 0.5f, true, &dxa);
    const std::vector<float> stored_grads = Snapshot(net.params.grads());
    const std::vector<float> stored_values = Snapshot(net.params.values());
    std::vector<float> values = stored_values, grads(net.params.size(), 0.0f);
    net.mlp.Forward(values, View(x), rpt, b);
    net.mlp.Backward(values, grads, View(x), View(c), rpt, b, 0.5f, true, &dxb);
    for (size_t l = 0; l < a.out.size(); ++l) {
      EXPECT_TRUE(testing::BitEqual({a.out[l].data(), size_t(a.out[l].size())},
                                    {b.out[l].data(), size_t(b.out[l].size())}))
          << "tasks " << tasks << " layer " << l;
    }
    EXPECT_TRUE(testing::BitEqual(grads, stored_grads)) << "tasks " << tasks;
    EXPECT_TRUE(
        testing::BitEqual({dx_a.data(), size_t(dx_a.size())}, {dx_b.data(), size_t(dx_b.size())}));
    // the stored slab is untouched by the functional calls
    EXPECT_TRUE(testing::BitEqual(net.params.grads(), stored_grads));
    EXPECT_TRUE(testing::BitEqual(net.params.values(), stored_values));
  }
}

// At θ' != θ: equals a second network that stores θ', and gradients land in the external buffer
// only (they accumulate there, as ParamSet gradients do).
TEST(MlpFunctional, AtOtherValuesEqualsACopyHoldingThem) {
  for (int tasks : {1, 3}) {
    const int64_t rpt = 4, rows = tasks * rpt;
    FunctionalNet net(tasks), copy(tasks);
    Rng rng(42);
    for (int k = 0; k < tasks; ++k) net.mlp.InitFanInUniform(k, rng);
    std::vector<float> theta_prime = Snapshot(net.params.values());
    for (float& v : theta_prime) v += static_cast<float>(0.1 * rng.Normal());
    std::copy(theta_prime.begin(), theta_prime.end(), copy.params.values().begin());
    const std::vector<float> stored = Snapshot(net.params.values());
    RowMatrix x = RandomMatrix(rows, 5, rng), c = RandomMatrix(rows, 3, rng);
    MlpCache a = net.mlp.MakeCache(rows), b = copy.mlp.MakeCache(rows);
    std::vector<float> grads(net.params.size(), 0.0f);
    for (int rep = 0; rep < 2; ++rep) {  // twice: accumulation
      net.mlp.Forward(theta_prime, View(x), rpt, a);
      net.mlp.Backward(theta_prime, grads, View(x), View(c), rpt, a, 1.0f, true, nullptr);
      copy.mlp.Forward(View(x), rpt, b);
      copy.mlp.Backward(View(x), View(c), rpt, b, 1.0f, true, nullptr);
    }
    ConstMatrixView ya = net.mlp.Output(a, rows), yb = copy.mlp.Output(b, rows);
    EXPECT_TRUE(testing::BitEqual({ya.data, size_t(rows * 3)}, {yb.data, size_t(rows * 3)}));
    EXPECT_TRUE(testing::BitEqual(grads, copy.params.grads()));
    EXPECT_TRUE(testing::BitEqual(net.params.values(), stored));
    for (float g : net.params.grads()) ASSERT_EQ(g, 0.0f);
  }
}

// MAML's inner loop: one θ'_i per task, task i's rows evaluated at θ'_i concurrently, each
// gradient into its own buffer, equals doing them one after another.
TEST(MlpFunctional, ConcurrentRowRangesAtPerTaskVectors) {
  const int tasks = 4;
  const int64_t rpt = 6, rows = tasks * rpt;
  FunctionalNet net(1);
  Rng rng(43);
  net.mlp.InitFanInUniform(0, rng);
  std::vector<std::vector<float>> theta(tasks), grads(tasks), serial_grads(tasks);
  for (int k = 0; k < tasks; ++k) {
    theta[k] = Snapshot(net.params.values());
    for (float& v : theta[k]) v += static_cast<float>(0.05 * rng.Normal());
    grads[k].assign(net.params.size(), 0.0f);
  }
  RowMatrix x = RandomMatrix(rows, 5, rng), c = RandomMatrix(rows, 3, rng);
  MlpCache cache = net.mlp.MakeCache(rows);
  RowMatrix y_serial(rows, 3);
  for (int k = 0; k < tasks; ++k) {
    ConstMatrixView xk{x.data() + k * rpt * 5, rpt, 5}, ck{c.data() + k * rpt * 3, rpt, 3};
    MlpCache one = net.mlp.MakeCache(rpt);
    serial_grads[k].assign(net.params.size(), 0.0f);
    net.mlp.Forward(theta[k], xk, rpt, one);
    net.mlp.Backward(theta[k], serial_grads[k], xk, ck, rpt, one, 1.0f, true, nullptr);
    std::copy_n(net.mlp.Output(one, rpt).data, rpt * 3, y_serial.data() + k * rpt * 3);
  }
  tbb::parallel_for(0, tasks, [&](int k) {
    net.mlp.ForwardRows(theta[k], 0, View(x), k * rpt, rpt, cache, Exec::kSerial);
    net.mlp.BackwardRows(theta[k], grads[k], 0, View(x), View(c), k * rpt, rpt, cache, 1.0f, true,
                         nullptr, Exec::kSerial);
  });
  for (int k = 0; k < tasks; ++k) {
    testing::ExpectNear({net.mlp.Output(cache, rows).data + k * rpt * 3, rpt, 3},
                        {y_serial.data() + k * rpt * 3, rpt, 3}, 1e-6, "y");
    for (size_t i = 0; i < grads[k].size(); ++i)
      ASSERT_NEAR(grads[k][i], serial_grads[k][i], 1e-5 * (1 + std::abs(serial_grads[k][i])))
          << "task " << k << " at " << i;
  }
}

TEST(MlpFunctional, RejectsVectorsOfTheWrongSize) {
  FunctionalNet net(1);
  MlpCache cache = net.mlp.MakeCache(2);
  RowMatrix x(2, 5), c(2, 3);
  std::vector<float> short_values(net.params.size() - 1), values(net.params.size());
  std::vector<float> grads(net.params.size()), none;
  EXPECT_THROW(net.mlp.Forward(short_values, View(x), 2, cache), Error);
  net.mlp.Forward(values, View(x), 2, cache);
  EXPECT_THROW(net.mlp.Backward(values, none, View(x), View(c), 2, cache, 1.0f, true, nullptr),
               Error);
  // no weight gradients wanted: no gradient vector needed
  net.mlp.Backward(values, none, View(x), View(c), 2, cache, 1.0f, false, nullptr);
  net.params.SetFrozen(net.mlp.group(), true);
  net.mlp.Backward(values, none, View(x), View(c), 2, cache, 1.0f, true, nullptr);
}

TEST(Mlp, RejectsRowsAboveCapacity) {
  ParamSet params;
  Mlp m(params, "m", 1, {3, 4}, Activation::kRelu, Activation::kNone, params.AddGroup("g"));
  params.Allocate();
  MlpCache cache = m.MakeCache(2);
  RowMatrix x(3, 3);
  EXPECT_THROW(m.Forward(View(x), 3, cache), Error);
}

}  // namespace
}  // namespace apb::nn
