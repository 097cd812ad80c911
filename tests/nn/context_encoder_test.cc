// PEARL's posterior machinery: the product of Gaussians against the closed form of two factors
// and against its precision-weighted definition, its backward and the encoder's (KL and the
// reparameterised z) against finite differences, the KL against its hand form, determinism over
// thread counts, and bad input.
#include "nn/context_encoder.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "common/expect_error.h"
#include "nn/product_of_gaussians.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::Dot;
using testing::RandomMatrix;

RowMatrix PositiveMatrix(int64_t rows, int64_t cols, Rng& rng) {
  RowMatrix m(rows, cols);
  for (int64_t i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.Uniform(0.3, 2.0));
  return m;
}

TEST(ProductOfGaussiansTest, TwoFactorsGiveTheClosedForm) {
  // N(m1, v1) N(m2, v2) ∝ N((m1 v2 + m2 v1) / (v1 + v2), v1 v2 / (v1 + v2))
  RowMatrix mean(2, 1), var(2, 1), out_mean(1, 1), out_var(1, 1);
  mean << 1.0f, -2.0f;
  var << 0.5f, 2.0f;
  const std::vector<int64_t> offsets = {0, 2};
  ProductOfGaussians(View(mean), View(var), offsets, View(out_mean), View(out_var));
  EXPECT_NEAR(out_var(0, 0), 0.5 * 2.0 / 2.5, 1e-7);
  EXPECT_NEAR(out_mean(0, 0), (1.0 * 2.0 - 2.0 * 0.5) / 2.5, 1e-7);
}

TEST(ProductOfGaussiansTest, TasksOfDifferentLengthsAreIndependent) {
  Rng rng(3);
  const RowMatrix mean = RandomMatrix(7, 3, rng), var = PositiveMatrix(7, 3, rng);
  const std::vector<int64_t> offsets = {0, 1, 5, 7};  // 1, 4 and 2 factors
  RowMatrix out_mean(3, 3), out_var(3, 3);
  ProductOfGaussians(View(mean), View(var), offsets, View(out_mean), View(out_var));
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j) {
      double prec = 0, num = 0;
      for (int64_t r = offsets[k]; r < offsets[k + 1]; ++r) {
        prec += 1.0 / var(r, j);
        num += mean(r, j) / var(r, j);
      }
      EXPECT_NEAR(out_var(k, j), 1.0 / prec, 1e-6);
      EXPECT_NEAR(out_mean(k, j), num / prec, 1e-6);
    }
  // a single factor is its own product
  EXPECT_FLOAT_EQ(out_mean(0, 1), mean(0, 1));
  EXPECT_FLOAT_EQ(out_var(0, 2), var(0, 2));
}

TEST(ProductOfGaussiansTest, BackwardMatchesFiniteDifferences) {
  Rng rng(5);
  RowMatrix mean = RandomMatrix(6, 2, rng), var = PositiveMatrix(6, 2, rng);
  const std::vector<int64_t> offsets = {0, 2, 6};
  const RowMatrix c_mean = RandomMatrix(2, 2, rng), c_var = RandomMatrix(2, 2, rng);
  RowMatrix out_mean(2, 2), out_var(2, 2), d_mean(6, 2), d_var(6, 2);
  auto loss = [&] {
    ProductOfGaussians(View(mean), View(var), offsets, View(out_mean), View(out_var));
    return Dot(View(out_mean), c_mean) + Dot(View(out_var), c_var);
  };
  loss();
  ProductOfGaussiansBackward(View(mean), View(var), offsets, View(out_mean), View(out_var),
                             View(c_mean), View(c_var), View(d_mean), View(d_var));
  const testing::GradCheck opt{.eps = 1e-3, .atol = 1e-3, .rtol = 1e-2};
  testing::ExpectGradient({mean.data(), 12}, {d_mean.data(), 12}, loss, opt, "d_mean");
  testing::ExpectGradient({var.data(), 12}, {d_var.data(), 12}, loss, opt, "d_var");
}

TEST(ProductOfGaussiansTest, BadInputIsRefusedByName) {
  RowMatrix mean(2, 1), var(2, 1), out_mean(1, 1), out_var(1, 1);
  mean.setZero();
  var << 1.0f, 0.0f;
  const std::vector<int64_t> offsets = {0, 2}, empty_task = {0, 0, 2};
  apb::testing::ExpectErrorMentions(
      [&] { ProductOfGaussians(View(mean), View(var), offsets, View(out_mean), View(out_var)); },
      "var row 1");
  RowMatrix two_mean(2, 1), two_var(2, 1);
  apb::testing::ExpectErrorMentions(
      [&] {
        ProductOfGaussians(View(mean), View(var), empty_task, View(two_mean), View(two_var));
      },
      "task 0 has no factor rows");
}

struct EncoderFixture {
  static constexpr int64_t kIn = 6, kLatent = 3;
  ParamSet params;
  ContextEncoder encoder{params, "encoder", {.in_dim = kIn, .hidden = {16, 16}, .latent = kLatent},
                         params.AddGroup("encoder")};
  std::vector<int64_t> offsets = {0, 4, 9};  // two tasks, 4 and 5 transitions
  RowMatrix context;
  ContextEncoderCache cache;
  EncoderFixture() {
    params.Allocate();
    Rng rng(11);
    encoder.InitFanInUniform(rng);
    context = RandomMatrix(offsets.back(), kIn, rng);
    cache = encoder.MakeCache(16, 4);
  }
  // kl_weight * sum KL + <c_z, z> with the eps of stream `seed`
  double Loss(float kl_weight, const RowMatrix& c_z, uint64_t seed) {
    encoder.Infer(View(context), offsets, cache);
    std::vector<Rng> streams = {Rng(seed)};
    encoder.SampleZ(streams, cache);
    return kl_weight * encoder.KlSum(cache) + Dot(encoder.Z(cache), c_z);
  }
};

TEST(ContextEncoderTest, KlToTheStandardNormalMatchesItsHandForm) {
  EncoderFixture f;
  f.encoder.Infer(View(f.context), f.offsets, f.cache);
  for (int64_t k = 0; k < 2; ++k) {
    double kl = 0;
    for (int64_t j = 0; j < f.kLatent; ++j) {
      const double m = f.encoder.Mean(f.cache).Row(k)[j], v = f.encoder.Var(f.cache).Row(k)[j];
      kl += 0.5 * (v + m * m - 1.0 - std::log(v));
    }
    EXPECT_NEAR(f.encoder.Kl(f.cache).Row(k)[0], kl, 1e-5 * (1 + kl)) << k;
  }
}

TEST(ContextEncoderTest, BackwardMatchesFiniteDifferences) {
  EncoderFixture f;
  Rng rng(13);
  const RowMatrix c_z = RandomMatrix(2, f.kLatent, rng);
  for (float kl_weight : {0.0f, 0.1f}) {
    f.Loss(kl_weight, c_z, 17);
    f.params.ZeroGrad();
    f.encoder.Backward(View(f.context), View(c_z), kl_weight, f.cache);
    const std::vector<float> analytic(f.params.grads().begin(), f.params.grads().end());
    testing::ExpectGradient(f.params.values(), analytic, [&] { return f.Loss(kl_weight, c_z, 17); },
                            {.eps = 1e-3, .atol = 2e-3, .rtol = 2e-2, .max_checks = 300},
                            kl_weight == 0.0f ? "d z only" : "d z and KL");
  }
  // the KL alone (no d_z): the prior's pull
  f.Loss(1.0f, RowMatrix::Zero(2, f.kLatent), 17);
  f.params.ZeroGrad();
  f.encoder.Backward(View(f.context), {}, 1.0f, f.cache);
  const std::vector<float> analytic(f.params.grads().begin(), f.params.grads().end());
  testing::ExpectGradient(f.params.values(), analytic,
                          [&] { return f.Loss(1.0f, RowMatrix::Zero(2, f.kLatent), 17); },
                          {.eps = 1e-3, .atol = 2e-3, .rtol = 2e-2, .max_checks = 300}, "KL");
}

TEST(ContextEncoderTest, SameBitsOnAnyThreadCount) {
  std::vector<float> z[2], grads[2];
  for (int t : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, t);
    EncoderFixture f;
    Rng rng(19);
    const RowMatrix c_z = RandomMatrix(2, f.kLatent, rng);
    f.Loss(0.1f, c_z, 23);
    f.params.ZeroGrad();
    f.encoder.Backward(View(f.context), View(c_z), 0.1f, f.cache);
    const ConstMatrixView zv = f.encoder.Z(f.cache);
    z[t - 1].assign(zv.data, zv.data + zv.rows * zv.cols);
    grads[t - 1].assign(f.params.grads().begin(), f.params.grads().end());
  }
  EXPECT_EQ(z[0], z[1]);
  EXPECT_EQ(grads[0], grads[1]);
}

TEST(ContextEncoderTest, TooLargeAContextIsRefused) {
  EncoderFixture f;
  RowMatrix big = RowMatrix::Zero(20, f.kIn);
  const std::vector<int64_t> offsets = {0, 20};
  apb::testing::ExpectErrorMentions([&] { f.encoder.Infer(View(big), offsets, f.cache); },
                               "exceed the cache");
}

}  // namespace
}  // namespace apb::nn
