#include "nn/grad_clip.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "common/error.h"

namespace apb::nn {
namespace {

struct Fixture {
  ParamSet p;
  int a = p.AddGroup("a"), b = p.AddGroup("b"), c = p.AddGroup("c");
  int ta = p.AddTensor("ta", {2}, a), tb = p.AddTensor("tb", {1}, b),
      tc = p.AddTensor("tc", {1}, c);
  Fixture() {
    p.Allocate();
    p.Grad(ta)[0] = 3.0f;
    p.Grad(ta)[1] = 4.0f;
    p.Grad(tb)[0] = 12.0f;
    p.Grad(tc)[0] = 100.0f;
  }
};

// clip_grad_norm_ by hand: norm over a and b is sqrt(9 + 16 + 144) = 13.
TEST(GradClip, ScalesGroupsByMaxNormOverNormPlusEps) {
  Fixture f;
  const int groups[] = {f.a, f.b};
  EXPECT_DOUBLE_EQ(GradNorm(groups, f.p), 13.0);
  const double norm = ClipGradNorm(6.5f, groups, f.p);
  EXPECT_DOUBLE_EQ(norm, 13.0);
  const double coef = 6.5 / (13.0 + 1e-6);
  EXPECT_FLOAT_EQ(f.p.Grad(f.ta)[0], static_cast<float>(3.0 * coef));
  EXPECT_FLOAT_EQ(f.p.Grad(f.ta)[1], static_cast<float>(4.0 * coef));
  EXPECT_FLOAT_EQ(f.p.Grad(f.tb)[0], static_cast<float>(12.0 * coef));
  EXPECT_EQ(f.p.Grad(f.tc)[0], 100.0f);  // not listed: untouched
}

TEST(GradClip, LeavesGradientsWithinTheBoundUnchanged) {
  Fixture f;
  const int groups[] = {f.a, f.b};
  ClipGradNorm(13.0f, groups, f.p);  // 13 / (13 + 1e-6) < 1 scales, as torch does
  EXPECT_LT(f.p.Grad(f.tb)[0], 12.0f);
  Fixture g;
  ClipGradNorm(13.01f, groups, g.p);
  EXPECT_EQ(g.p.Grad(g.tb)[0], 12.0f);
  EXPECT_EQ(g.p.Grad(g.ta)[0], 3.0f);
}

TEST(GradClip, AllUnfrozenGroupsByDefault) {
  Fixture f;
  f.p.SetFrozen(f.c, true);
  EXPECT_DOUBLE_EQ(ClipGradNorm(1.0f, f.p), 13.0);
  EXPECT_EQ(f.p.Grad(f.tc)[0], 100.0f);
  EXPECT_NEAR(f.p.Grad(f.tb)[0], 12.0 / 13.0, 1e-6);
  f.p.SetFrozen(f.c, false);
  EXPECT_NEAR(GradNorm({}, f.p), std::sqrt(1.0 + 100.0 * 100.0), 1e-6);
}

TEST(GradClip, FlatSpanAndNonFiniteNorm) {
  std::vector<float> g = {6.0f, 8.0f};
  EXPECT_DOUBLE_EQ(ClipGradNorm(5.0f, g), 10.0);
  EXPECT_FLOAT_EQ(g[0], static_cast<float>(6.0 * 5.0 / (10.0 + 1e-6)));
  std::vector<float> bad = {std::numeric_limits<float>::quiet_NaN(), 1.0f};
  EXPECT_TRUE(std::isnan(ClipGradNorm(1.0f, bad)));
  EXPECT_EQ(bad[1], 1.0f);
  EXPECT_THROW(ClipGradNorm(0.0f, g), Error);
  Fixture f;
  const int unknown[] = {7};
  EXPECT_THROW(GradNorm(unknown, f.p), Error);
}

}  // namespace
}  // namespace apb::nn
