#include "nn/stacked_affine.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "nn/affine.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

constexpr int kTasks = 4;
constexpr int64_t kRows = 3, kIn = 5, kOut = 6;

struct Fixture {
  ParamSet params;
  int group = params.AddGroup("adapters");
  StackedAffine layer{params, "g", kTasks, kIn, kOut, group};
  Rng rng{21};
  RowMatrix x, c, y{kTasks * kRows, kOut};
  Fixture() {
    params.Allocate();
    for (int k = 0; k < kTasks; ++k) layer.InitFanInUniform(k, rng);
    x = RandomMatrix(kTasks * kRows, kIn, rng);
    c = RandomMatrix(kTasks * kRows, kOut, rng);
  }
  double Loss() {
    layer.Forward(View(x), kRows, View(y));
    return testing::Dot(View(y), c);
  }
};

TEST(StackedAffine, EqualsSeparateAffineLayersPerTask) {
  Fixture f;
  f.Loss();
  RowMatrix dx(kTasks * kRows, kIn);
  MatrixView dx_view = View(dx);
  f.layer.Backward(View(f.x), View(f.c), kRows, 1.0f, true, &dx_view);
  for (int k = 0; k < kTasks; ++k) {
    // task k alone: its own weights, its own rows
    RowMatrix y(kRows, kOut), dxk(kRows, kIn);
    RowMatrix dw = RowMatrix::Zero(kOut, kIn), db = RowMatrix::Zero(1, kOut);
    const float* xk = f.x.data() + k * kRows * kIn;
    const float* ck = f.c.data() + k * kRows * kOut;
    AffineForward(kRows, kIn, kOut, xk, f.layer.Weight(k), f.layer.Bias(k), y.data(),
                  Exec::kSerial);
    AffineBackward(kRows, kIn, kOut, xk, f.layer.Weight(k), ck, 1.0f, dxk.data(), dw.data(),
                   db.data(), Exec::kSerial);
    EXPECT_EQ(0, std::memcmp(y.data(), f.y.data() + k * kRows * kOut, y.size() * 4)) << k;
    EXPECT_EQ(0, std::memcmp(dxk.data(), dx.data() + k * kRows * kIn, dxk.size() * 4)) << k;
    EXPECT_EQ(0, std::memcmp(dw.data(), f.layer.WeightGrad(k), dw.size() * 4)) << k;
    EXPECT_EQ(0, std::memcmp(db.data(), f.layer.BiasGrad(k), db.size() * 4)) << k;
    RowMatrix naive = testing::NaiveAffine(RowMatrix(Eigen::Map<const RowMatrix>(xk, kRows, kIn)),
                                           f.layer.Weight(k), f.layer.Bias(k), kOut);
    testing::ExpectNear(View(y), View(naive), 1e-6, "naive");
  }
}

TEST(StackedAffine, BackwardMatchesFiniteDifferences) {
  Fixture f;
  RowMatrix dx(kTasks * kRows, kIn);
  MatrixView dx_view = View(dx);
  f.Loss();
  f.layer.Backward(View(f.x), View(f.c), kRows, 1.0f, true, &dx_view);
  auto loss = [&] { return f.Loss(); };
  testing::ExpectGradient(f.params.values(), f.params.grads(), loss, {}, "params");
  testing::ExpectGradient({f.x.data(), size_t(f.x.size())}, {dx.data(), size_t(dx.size())}, loss,
                          {}, "d_x");
}

TEST(StackedAffine, FrozenGroupDoesNoWeightGradientWorkButPassesInputGradients) {
  Fixture f;
  RowMatrix dx_free(kTasks * kRows, kIn), dx_frozen(kTasks * kRows, kIn);
  MatrixView v_free = View(dx_free), v_frozen = View(dx_frozen);
  f.Loss();
  f.layer.Backward(View(f.x), View(f.c), kRows, 1.0f, true, &v_free);
  f.params.ZeroGrad();
  f.params.SetFrozen(f.group, true);
  f.layer.Backward(View(f.x), View(f.c), kRows, 1.0f, true, &v_frozen);
  for (float g : f.params.grads()) ASSERT_EQ(g, 0.0f);
  EXPECT_TRUE(dx_free == dx_frozen);
  EXPECT_GT(dx_frozen.norm(), 0.0f);
}

// Functional form at a perturbed vector: the result of the ordinary form after writing that
// vector into the slab, and gradients into the caller's vector only.
TEST(StackedAffine, FunctionalFormAtAVectorEqualsStoringIt) {
  Fixture f;
  std::vector<float> theta(f.params.values().begin(), f.params.values().end());
  for (float& v : theta) v += static_cast<float>(0.1 * f.rng.Normal());
  std::vector<float> grads(theta.size(), 0.0f);
  RowMatrix y(kTasks * kRows, kOut), dx(kTasks * kRows, kIn), dx_ref(kTasks * kRows, kIn);
  MatrixView dx_view = View(dx), dx_ref_view = View(dx_ref);
  f.layer.Forward(theta, View(f.x), kRows, View(y));
  f.layer.Backward(theta, grads, View(f.x), View(f.c), kRows, 1.0f, true, &dx_view);
  for (float g : f.params.grads()) ASSERT_EQ(g, 0.0f);
  std::copy(theta.begin(), theta.end(), f.params.values().begin());
  f.Loss();
  f.layer.Backward(View(f.x), View(f.c), kRows, 1.0f, true, &dx_ref_view);
  EXPECT_TRUE(y == f.y);
  EXPECT_TRUE(dx == dx_ref);
  EXPECT_TRUE(testing::BitEqual(grads, f.params.grads()));
  std::vector<float> short_theta(theta.size() - 1);
  EXPECT_THROW(f.layer.Forward(short_theta, View(f.x), kRows, View(y)), Error);
}

TEST(StackedAffine, RejectsWrongShapes) {
  Fixture f;
  RowMatrix bad(kTasks * kRows + 1, kIn);
  EXPECT_THROW(f.layer.Forward(View(bad), kRows, View(f.y)), Error);
}

}  // namespace
}  // namespace apb::nn
