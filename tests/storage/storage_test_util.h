// Helpers of the tests/storage tests: a synthetic dataset, bitwise comparisons, temporary
// paths and the message of an expected apb::Error.
#pragma once

#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/rng.h"
#include "storage/dataset.h"

namespace apb::storage {

// n transitions, episodes of length 5 alternately ending terminal and timeout, the last open.
inline Dataset MakeData(int64_t n, int64_t ds = 17, int64_t da = 6, uint64_t seed = 1) {
  Dataset d;
  d.info = {"halfcheetah", -2.0, 7, "test", 100, APB_VERSION, ds, da};
  Rng rng(seed);
  auto fill = [&](std::vector<float>& v, size_t size) {
    v.resize(size);
    for (float& x : v) x = static_cast<float>(rng.Normal());
  };
  fill(d.observations, n * ds);
  fill(d.next_observations, n * ds);
  fill(d.actions, n * da);
  fill(d.rewards, n);
  if (n > 0) d.rewards[0] = -0.0f;  // bit-exact means the sign of zero too
  d.terminals.assign(n, 0);
  d.timeouts.assign(n, 0);
  for (int64_t r = 0; r < n; ++r) {
    if (r % 5 == 0) d.episode_starts.push_back(r);
    if (r % 5 == 4 && r + 1 < n) (r % 10 == 4 ? d.terminals : d.timeouts)[r] = 1;
  }
  return d;
}

template <class T>
bool BitEqual(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

inline void ExpectSame(const Dataset& a, const Dataset& b) {
  EXPECT_TRUE(BitEqual(a.observations, b.observations));
  EXPECT_TRUE(BitEqual(a.next_observations, b.next_observations));
  EXPECT_TRUE(BitEqual(a.actions, b.actions));
  EXPECT_TRUE(BitEqual(a.rewards, b.rewards));
  EXPECT_EQ(a.terminals, b.terminals);
  EXPECT_EQ(a.timeouts, b.timeouts);
  EXPECT_EQ(a.episode_starts, b.episode_starts);
  EXPECT_EQ(a.info.task_family, b.info.task_family);
  EXPECT_EQ(a.info.task_param, b.info.task_param);
  EXPECT_EQ(a.info.seed, b.info.seed);
  EXPECT_EQ(a.info.horizon, b.info.horizon);
  EXPECT_EQ(a.info.policy_source, b.info.policy_source);
}

inline std::string Path(const std::string& name) { return ::testing::TempDir() + "/" + name; }

// Runs fn and returns the apb::Error message ("" if nothing was thrown).
template <class Fn>
std::string ErrorOf(Fn fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Whether two datasets are the same bit for bit (values, flags, starts, identity).
inline bool SameBits(const Dataset& a, const Dataset& b) {
  return BitEqual(a.observations, b.observations) &&
         BitEqual(a.next_observations, b.next_observations) && BitEqual(a.actions, b.actions) &&
         BitEqual(a.rewards, b.rewards) && a.terminals == b.terminals &&
         a.timeouts == b.timeouts && a.episode_starts == b.episode_starts &&
         a.info.task_family == b.info.task_family &&
         BitEqual(std::vector<double>{a.info.task_param}, std::vector<double>{b.info.task_param}) &&
         a.info.seed == b.info.seed && a.info.horizon == b.info.horizon &&
         a.info.policy_source == b.info.policy_source && a.info.obs_dim == b.info.obs_dim &&
         a.info.act_dim == b.info.act_dim && a.layout == b.layout;
}

}  // namespace apb::storage
