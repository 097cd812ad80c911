#include "nn/activation.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

class ActivationTest : public ::testing::TestWithParam<Activation> {};

TEST_P(ActivationTest, BackwardMatchesFiniteDifferences) {
  const Activation act = GetParam();
  Rng rng(11);
  RowMatrix z = testing::RandomMatrix(8, 16, rng), c = testing::RandomMatrix(8, 16, rng);
  // keep ReLU inputs away from its kink so central differences are exact
  for (int64_t i = 0; i < z.size(); ++i)
    if (std::abs(z.data()[i]) < 0.05f) z.data()[i] = 0.3f;
  RowMatrix y = z;
  ActivationForward(act, y.size(), y.data());
  RowMatrix dz(8, 16);
  ActivationBackward(act, y.size(), y.data(), c.data(), dz.data());
  auto loss = [&] {
    RowMatrix t = z;
    ActivationForward(act, t.size(), t.data());
    return testing::Dot(View(t), c);
  };
  testing::ExpectGradient({z.data(), size_t(z.size())}, {dz.data(), size_t(dz.size())}, loss, {},
                          ActivationName(act));
}

INSTANTIATE_TEST_SUITE_P(All, ActivationTest,
                         ::testing::Values(Activation::kNone, Activation::kRelu, Activation::kTanh,
                                           Activation::kSigmoid, Activation::kSoftplus,
                                           Activation::kExp));

// Forward against the definitions in double, including inputs where a naive float formula
// overflows (softplus(100) = 100, sigmoid(-100) = 0) or cancels (softplus(-30) = e^-30).
TEST(Activation, ExpBasedForwardMatchesDoubleDefinitions) {
  const std::vector<float> z = {-100.0f, -30.0f, -3.0f, -0.5f, 0.0f, 0.25f, 2.0f, 30.0f, 100.0f};
  for (Activation act : {Activation::kSigmoid, Activation::kSoftplus, Activation::kExp}) {
    std::vector<float> y = z;
    ActivationForward(act, y.size(), y.data());
    for (size_t i = 0; i < z.size(); ++i) {
      const double x = z[i];
      double want = 0;
      if (act == Activation::kSigmoid) want = 1.0 / (1.0 + std::exp(-x));
      if (act == Activation::kSoftplus)
        want = x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
      if (act == Activation::kExp) want = std::exp(x);
      if (act == Activation::kExp && x > 80) continue;  // overflows float by design
      EXPECT_NEAR(y[i], want, 2e-7 * std::abs(want) + 1e-30) << ActivationName(act) << " at " << x;
    }
  }
}

// Backward through the output at points where the float derivative is delicate: softplus's
// 1 - e^-y for tiny y (z = -30: derivative e^-30, not 0) and the saturated ends. Sigmoid's
// y (1 - y) near y = 1 inherits the float spacing of y (6e-8), like tanh's 1 - y^2: absolute
// tolerance there.
TEST(Activation, ExpBasedBackwardMatchesDoubleDerivatives) {
  const std::vector<float> z = {-30.0f, -8.0f, -1.0f, 0.0f, 1.5f, 8.0f, 30.0f};
  for (Activation act : {Activation::kSigmoid, Activation::kSoftplus, Activation::kExp}) {
    std::vector<float> y = z, dz(z.size()), ones(z.size(), 1.0f);
    ActivationForward(act, y.size(), y.data());
    ActivationBackward(act, y.size(), y.data(), ones.data(), dz.data());
    for (size_t i = 0; i < z.size(); ++i) {
      const double x = z[i], s = 1.0 / (1.0 + std::exp(-x));
      const double want = act == Activation::kSigmoid    ? s * (1 - s)
                          : act == Activation::kSoftplus ? s
                                                         : std::exp(x);
      const double abs_tol = act == Activation::kSigmoid ? 1e-7 : 1e-30;
      EXPECT_NEAR(dz[i], want, 1e-6 * std::abs(want) + abs_tol)
          << ActivationName(act) << " at " << x;
    }
  }
}

TEST(Activation, ParallelEqualsSerialBitwise) {
  for (Activation act :
       {Activation::kTanh, Activation::kSigmoid, Activation::kSoftplus, Activation::kExp}) {
    Rng rng(12);
    RowMatrix a = testing::RandomMatrix(300, 257, rng), b = a,
              c = testing::RandomMatrix(300, 257, rng);
    RowMatrix da(300, 257), db(300, 257);
    ActivationForward(act, a.size(), a.data(), Exec::kSerial);
    ActivationBackward(act, a.size(), a.data(), c.data(), da.data(), Exec::kSerial);
    for (int threads : {1, 2}) {
      tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
      RowMatrix bt = b;
      ActivationForward(act, bt.size(), bt.data(), Exec::kParallel);
      ActivationBackward(act, bt.size(), bt.data(), c.data(), db.data(), Exec::kParallel);
      EXPECT_TRUE(testing::BitEqual({a.data(), size_t(a.size())}, {bt.data(), size_t(bt.size())}))
          << ActivationName(act) << " threads " << threads;
      EXPECT_TRUE(testing::BitEqual({da.data(), size_t(da.size())}, {db.data(), size_t(db.size())}))
          << ActivationName(act) << " backward, threads " << threads;
    }
  }
}

}  // namespace
}  // namespace apb::nn
