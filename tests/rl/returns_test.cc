// Returns, GAE and the rollout store against hand computation: terminations cut the
// bootstrap, truncations and the rollout's end bootstrap from the next value, nothing crosses
// an episode boundary; GAE with λ = 1 is the bootstrapped return less the value.
#include "rl/returns.h"

#include <gtest/gtest.h>

#include "common/expect_error.h"
#include "common/rng.h"
#include "rl/rollout_store.h"
#include "rl/trajectory_buffer.h"

namespace apb::rl {
namespace {

// env 0 of a 2-environment rollout of 5 steps: terminated at t = 1, truncated at t = 3.
// env 1: no boundary. Rows are time-major: row t * 2 + e.
struct Fixture {
  RolloutShape shape{5, 2};
  std::vector<float> reward = {1, 0, 2, 0, 3, 0, 4, 0, 5, 1};
  std::vector<uint8_t> terminated = {0, 0, 1, 0, 0, 0, 0, 0, 0, 0};
  std::vector<uint8_t> truncated = {0, 0, 0, 0, 0, 0, 1, 0, 0, 0};
  std::vector<float> next_value = {10, 0, 20, 0, 30, 0, 40, 0, 50, 8};
  std::vector<float> value = {1, 0, 1, 0, 1, 0, 1, 0, 1, 0};
  std::vector<float> Env(const std::vector<float>& rows, int e) const {
    std::vector<float> out;
    for (int t = 0; t < 5; ++t) out.push_back(rows[t * 2 + e]);
    return out;
  }
};

TEST(ReturnsTest, DiscountedReturnsByHand) {
  Fixture f;
  std::vector<float> ret(10);
  DiscountedReturns(f.shape, f.reward, f.terminated, f.truncated, f.next_value, 0.5, ret);
  // t4: 5 + .5*50; t3 (truncated): 4 + .5*40; t2: 3 + .5*24; t1 (terminated): 2; t0: 1 + .5*2
  EXPECT_EQ(f.Env(ret, 0), (std::vector<float>{2, 2, 15, 24, 30}));
  // env 1: t4 1 + .5*8 = 5, then halved at every earlier step
  EXPECT_EQ(f.Env(ret, 1), (std::vector<float>{0.3125f, 0.625f, 1.25f, 2.5f, 5}));
  DiscountedReturns(f.shape, f.reward, f.terminated, f.truncated, {}, 0.5, ret);
  EXPECT_EQ(f.Env(ret, 0), (std::vector<float>{2, 2, 5, 4, 5}));  // no bootstrap
}

TEST(ReturnsTest, GaeByHand) {
  Fixture f;
  std::vector<float> adv(10), ret(10);
  Gae(f.shape, f.reward, f.value, f.next_value, f.terminated, f.truncated, 0.5, 0.5, adv, ret);
  // δ = r + .5 (1 - term) next_value - v: t4 29, t3 23, t2 17, t1 1, t0 5;
  // A = δ + .25 (1 - done) A': t2 17 + .25*23, t0 5 + .25*1
  EXPECT_EQ(f.Env(adv, 0), (std::vector<float>{5.25f, 1, 22.75f, 23, 29}));
  EXPECT_EQ(f.Env(ret, 0), (std::vector<float>{6.25f, 2, 23.75f, 24, 30}));
}

TEST(ReturnsTest, GaeWithLambdaOneIsTheBootstrappedReturnLessTheValue) {
  const RolloutShape shape{40, 3};
  Rng rng(7);
  std::vector<float> r(120), v(120), nv(120), adv(120), gae_ret(120), ret(120);
  std::vector<uint8_t> term(120), trunc(120);
  for (int i = 0; i < 120; ++i) {
    r[i] = static_cast<float>(rng.Uniform(-1, 1));
    v[i] = static_cast<float>(rng.Uniform(-1, 1));
    nv[i] = static_cast<float>(rng.Uniform(-1, 1));
    term[i] = rng.Uniform(0, 1) < 0.05;
    trunc[i] = !term[i] && rng.Uniform(0, 1) < 0.05;
  }
  // a bootstrapped return needs next_value[t] == value[t+1] inside an episode
  for (int t = 0; t + 1 < 40; ++t)
    for (int e = 0; e < 3; ++e)
      if (!term[t * 3 + e] && !trunc[t * 3 + e]) nv[t * 3 + e] = v[(t + 1) * 3 + e];
  Gae(shape, r, v, nv, term, trunc, 0.9, 1.0, adv, gae_ret);
  DiscountedReturns(shape, r, term, trunc, nv, 0.9, ret);
  for (int i = 0; i < 120; ++i) EXPECT_NEAR(gae_ret[i], ret[i], 1e-5) << i;
}

TEST(ReturnsTest, NormalizeAndBadSizes) {
  std::vector<float> x = {1, 2, 3, 4};
  NormalizeInPlace(x);
  EXPECT_NEAR(x[0], -1.3416408f, 1e-6);
  EXPECT_NEAR(x[0] + x[1] + x[2] + x[3], 0.0f, 1e-6);
  std::vector<float> ret(3);
  testing::ExpectErrorMentions(
      [&] {
        DiscountedReturns({2, 2}, std::vector<float>(4), std::vector<uint8_t>(4),
                          std::vector<uint8_t>(4), {}, 0.9, ret);
      },
      "an array has 3 rows, the rollout 4 (2 steps x 2 environments)");
}

TEST(RolloutStoreTest, HoldsStepsAndFindsTheirEpisodes) {
  RolloutStore store(2, 4, 1, 1);
  const uint8_t ends[4][2] = {{0, 0}, {1, 0}, {0, 0}, {0, 1}};
  for (int t = 0; t < 4; ++t) {
    const float obs[2] = {float(t), float(-t)}, act[2] = {0.5f, -0.5f}, rew[2] = {1, 2};
    const uint8_t none[2] = {0, 0};
    const float lp[2] = {-1.0f * t, -2.0f};
    store.Add({2, 1, 1, obs, act, rew, obs, none, ends[t]}, lp);
  }
  EXPECT_EQ(store.shape().rows(), 8);
  EXPECT_EQ(store.obs()[5], -2.0f);  // t = 2, env 1
  EXPECT_EQ(store.log_prob()[6], -3.0f);
  const std::vector<EpisodeSpan> eps = store.Episodes();
  ASSERT_EQ(eps.size(), 3u);
  EXPECT_EQ(eps[0].env, 0);
  EXPECT_EQ(eps[0].length, 2);
  EXPECT_TRUE(eps[0].complete);
  EXPECT_EQ(eps[1].first_step, 2);
  EXPECT_FALSE(eps[1].complete);  // env 0's second episode runs past the store
  EXPECT_EQ(eps[2].env, 1);
  EXPECT_EQ(eps[2].length, 4);
  EXPECT_TRUE(eps[2].complete);
  const float one[2] = {0, 0};
  const uint8_t none[2] = {0, 0};
  const float lp[2] = {0, 0};
  testing::ExpectErrorMentions([&] { store.Add({2, 1, 1, one, one, one, one, none, none}, lp); },
                               "full after 4 steps");
  store.Clear();
  testing::ExpectErrorMentions([&] { store.Add({1, 1, 1, one, one, one, one, none, none}, lp); },
                               "a step of 1 environments");
}

// Whole episodes into a ring: incomplete and too-long ones are skipped, the oldest is
// overwritten, and an episode reads back exactly.
TEST(TrajectoryBufferTest, KeepsRecentWholeEpisodes) {
  RolloutStore store(2, 6, 1, 1);
  // env 0: episodes of 2, 3 steps, then one cut off; env 1: one of 6 steps (too long for 4)
  const uint8_t term[6][2] = {{0, 0}, {1, 0}, {0, 0}, {0, 0}, {0, 0}, {0, 0}};
  const uint8_t trunc[6][2] = {{0, 0}, {0, 0}, {0, 0}, {0, 0}, {1, 0}, {0, 1}};
  for (int t = 0; t < 6; ++t) {
    const float obs[2] = {float(t), float(10 + t)}, act[2] = {0, 0}, rew[2] = {float(t), 1};
    const float lp[2] = {0, 0};
    store.Add({2, 1, 1, obs, act, rew, obs, term[t], trunc[t]}, lp);
  }
  TrajectoryBuffer buf(2, 4, 1, 1);
  EXPECT_EQ(buf.AddEpisodes(store), 2);  // env 0's two complete episodes
  ASSERT_EQ(buf.size(), 2);
  const int64_t first = buf.Slot(0), second = buf.Slot(1);
  EXPECT_EQ(buf.length(first), 2);
  EXPECT_TRUE(buf.terminated(first));
  EXPECT_EQ(buf.length(second), 3);
  EXPECT_FALSE(buf.terminated(second));
  EXPECT_EQ(std::vector<float>(buf.reward(second).begin(), buf.reward(second).end()),
            (std::vector<float>{2, 3, 4}));
  EXPECT_EQ(buf.AddEpisodes(store), 2);  // the ring wraps: the oldest two are replaced
  EXPECT_EQ(buf.total_added(), 4);
  EXPECT_EQ(buf.length(buf.Slot(0)), 2);
  Rng rng(3);
  for (int64_t s : buf.SampleSlots(20, rng)) EXPECT_TRUE(s == 0 || s == 1);
  testing::ExpectErrorMentions([&] { buf.Slot(2); }, "out of range");
}

}  // namespace
}  // namespace apb::rl
