#include "rl/algos/ppo.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/expect_error.h"

namespace apb::rl {
namespace {

// Four rows, clip 0.1: ratios e^0.2 and e^-0.3 against advantages 1 and -2, so each branch of
// the minimum is taken once per sign.
TEST(Ppo, ClippedSurrogateOnAHandMadeBatch) {
  const std::vector<float> old_lp = {0.0f, 0.0f, 1.0f, 1.0f};
  const std::vector<float> lp = {0.2f, -0.3f, 1.2f, 0.7f};
  const std::vector<float> adv = {1.0f, 1.0f, -2.0f, -2.0f};
  std::vector<float> d(4);
  const double loss = PpoPolicyLoss(lp, old_lp, adv, 0.1, d);
  const double up = std::exp(0.2), down = std::exp(-0.3);
  // row 0: min(1.2214, 1.1) clipped; row 1: min(0.7408, 0.9) unclipped;
  // row 2: min(-2.4428, -2.2) unclipped; row 3: min(-1.4816, -1.8) clipped
  EXPECT_NEAR(loss, -(1.1 + down - 2.0 * up - 1.8) / 4, 1e-6);
  EXPECT_EQ(d[0], 0.0f);
  EXPECT_NEAR(d[1], -down / 4, 1e-6);
  EXPECT_NEAR(d[2], 2.0 * up / 4, 1e-6);
  EXPECT_EQ(d[3], 0.0f);
  // the gradient is the loss's derivative (finite differences, away from the kinks)
  for (int i = 0; i < 4; ++i) {
    std::vector<float> plus = lp, minus = lp, scratch(4);
    plus[i] += 1e-3f;
    minus[i] -= 1e-3f;
    const double fd = (PpoPolicyLoss(plus, old_lp, adv, 0.1, scratch) -
                       PpoPolicyLoss(minus, old_lp, adv, 0.1, scratch)) /
                      (double(plus[i]) - minus[i]);
    EXPECT_NEAR(fd, d[i], 1e-4) << i;
  }
}

// Huber, clipped: row 0 takes the unclipped quadratic part, row 1 the unclipped linear part,
// row 2 the clipped error, which is larger, with its change beyond the clip (no gradient).
TEST(Ppo, ClippedHuberValueLossOnAHandMadeBatch) {
  const std::vector<float> v = {0.5f, 3.0f, 2.4f}, old_v = {0.2f, 1.0f, 1.0f};
  const std::vector<float> ret = {0.0f, 1.2f, 2.5f};
  std::vector<float> d(3);
  const double loss = PpoValueLoss(v, old_v, ret, 0.1, true, true, d);
  EXPECT_NEAR(loss, 0.5 * (0.125 + 1.3 + 0.9) / 3, 1e-6);
  EXPECT_NEAR(d[0], 0.5 * 0.5 / 3, 1e-7);
  EXPECT_NEAR(d[1], 0.5 * 1.0 / 3, 1e-7);
  EXPECT_EQ(d[2], 0.0f);
  // unclipped squared error: 0.5 mean (v - R)^2
  const double mse = PpoValueLoss(v, old_v, ret, 0.1, false, false, d);
  EXPECT_NEAR(mse, 0.5 * (0.25 + 3.24 + 0.01) / 3, 1e-6);
  EXPECT_NEAR(d[1], 0.5 * 2 * 1.8 / 3, 1e-6);
}

TEST(Ppo, PermutationIsAPermutationFixedBySeed) {
  std::vector<int64_t> a, b;
  Rng r1(5), r2(5);
  PpoPermutation(100, r1, a);
  PpoPermutation(100, r2, b);
  EXPECT_EQ(a, b);
  std::vector<int64_t> sorted = a;
  std::sort(sorted.begin(), sorted.end());
  for (int64_t i = 0; i < 100; ++i) EXPECT_EQ(sorted[i], i);
  EXPECT_NE(a, sorted);
}

TEST(Ppo, MismatchedSpansAreAnError) {
  std::vector<float> three(3), two(2);
  apb::testing::ExpectErrorMentions([&] { PpoPolicyLoss(three, two, three, 0.1, three); },
                                    "policy loss");
  apb::testing::ExpectErrorMentions(
      [&] { PpoValueLoss(three, three, two, 0.1, true, true, three); }, "value loss");
}

}  // namespace
}  // namespace apb::rl
