#include "nn/attention.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

using testing::LeftPadMask;
using testing::RandomMatrix;

// The naive oracle, in double: scores, masked softmax, weighted sum of v.
RowMatrix NaiveAttention(const AttentionShape& s, const RowMatrix& qkv,
                         const std::vector<uint8_t>& mask) {
  const int64_t T = s.seq_len, C = s.dim;
  RowMatrix out = RowMatrix::Zero(s.rows(), C);
  for (int64_t b = 0; b < s.batch; ++b)
    for (int64_t t = 0; t < T; ++t) {
      const int64_t r = b * T + t;
      if (!mask[r]) continue;
      std::vector<double> w(T, 0.0);
      double max = -1e300, sum = 0;
      for (int64_t u = 0; u <= t; ++u) {
        if (!mask[b * T + u]) continue;
        double dot = 0;
        for (int64_t i = 0; i < C; ++i) dot += double(qkv(r, i)) * qkv(b * T + u, C + i);
        w[u] = dot / std::sqrt(double(C));
        max = std::max(max, w[u]);
      }
      for (int64_t u = 0; u <= t; ++u) {
        w[u] = mask[b * T + u] ? std::exp(w[u] - max) : 0.0;
        sum += w[u];
      }
      for (int64_t u = 0; u <= t; ++u)
        for (int64_t i = 0; i < C; ++i) out(r, i) += float(w[u] / sum * qkv(b * T + u, 2 * C + i));
    }
  return out;
}

TEST(Attention, ForwardMatchesNaiveOracle) {
  const AttentionShape s{3, 9, 16};
  Rng rng(1);
  RowMatrix qkv = RandomMatrix(s.rows(), 3 * s.dim, rng), out(s.rows(), s.dim);
  const auto mask = LeftPadMask({9, 4, 1}, s.seq_len);
  AttentionCache cache = MakeAttentionCache(s.rows(), s.seq_len);
  AttentionForward(s, View(qkv), mask, {}, 0, View(out), cache);
  testing::ExpectNear(View(out), View(NaiveAttention(s, qkv, mask)), 1e-5, "out");
}

class AttentionGradTest : public ::testing::TestWithParam<bool> {};

// With and without dropout on the weights (a fixed seed makes the loss a smooth function).
TEST_P(AttentionGradTest, BackwardMatchesFiniteDifferences) {
  const DropoutConfig dropout{GetParam() ? 0.3f : 0.0f, true};
  const AttentionShape s{2, 5, 4};
  Rng rng(2);
  RowMatrix qkv = RandomMatrix(s.rows(), 3 * s.dim, rng), c = RandomMatrix(s.rows(), s.dim, rng);
  RowMatrix out(s.rows(), s.dim), d_qkv(s.rows(), 3 * s.dim);
  const auto mask = LeftPadMask({5, 3}, s.seq_len);
  AttentionCache cache = MakeAttentionCache(s.rows() + 4, s.seq_len + 1);
  auto loss = [&] {
    AttentionForward(s, View(qkv), mask, dropout, 77, View(out), cache);
    return testing::Dot(View(out), c);
  };
  loss();
  AttentionBackward(s, View(qkv), dropout, View(c), cache, View(d_qkv));
  testing::GradCheck opt;
  opt.max_checks = 1000;  // every coordinate
  testing::ExpectGradient({qkv.data(), size_t(qkv.size())}, {d_qkv.data(), size_t(d_qkv.size())},
                          loss, opt, "d_qkv");
}

INSTANTIATE_TEST_SUITE_P(Dropout, AttentionGradTest, ::testing::Bool());

// Changing a padded token's q, k or v, or any later token's, changes no valid output; padded
// query rows give zero output, and padded tokens get zero gradient.
TEST(Attention, MaskHidesPaddedAndFutureTokens) {
  const AttentionShape s{2, 6, 8};
  Rng rng(3);
  RowMatrix qkv = RandomMatrix(s.rows(), 3 * s.dim, rng), out(s.rows(), s.dim);
  const auto mask = LeftPadMask({6, 3}, s.seq_len);  // sequence 1: rows 6..8 padded
  AttentionCache cache = MakeAttentionCache(s.rows(), s.seq_len);
  AttentionForward(s, View(qkv), mask, {}, 0, View(out), cache);
  const RowMatrix base = out;
  for (int64_t r = 6; r < 9; ++r) {
    for (int64_t i = 0; i < s.dim; ++i) EXPECT_EQ(base(r, i), 0.0f) << "padded query row " << r;
  }
  // a padded token of sequence 1
  RowMatrix changed = qkv;
  for (int64_t i = 0; i < 3 * s.dim; ++i) changed(7, i) += 5.0f;
  AttentionForward(s, View(changed), mask, {}, 0, View(out), cache);
  EXPECT_TRUE(
      testing::BitEqual({out.data(), size_t(out.size())}, {base.data(), size_t(base.size())}));
  // a future token: t = 4 of sequence 0 changes rows 4, 5 only
  changed = qkv;
  for (int64_t i = 0; i < 3 * s.dim; ++i) changed(4, i) -= 3.0f;
  AttentionForward(s, View(changed), mask, {}, 0, View(out), cache);
  for (int64_t r = 0; r < s.rows(); ++r) {
    bool same = true;
    for (int64_t i = 0; i < s.dim; ++i) same = same && out(r, i) == base(r, i);
    EXPECT_EQ(same, r != 4 && r != 5) << "row " << r;
  }
  // gradient: nothing flows into padded tokens
  Rng rng2(4);
  RowMatrix d_out = RandomMatrix(s.rows(), s.dim, rng2), d_qkv(s.rows(), 3 * s.dim);
  AttentionForward(s, View(qkv), mask, {}, 0, View(out), cache);
  AttentionBackward(s, View(qkv), {}, View(d_out), cache, View(d_qkv));
  for (int64_t r = 6; r < 9; ++r)
    for (int64_t i = 0; i < 3 * s.dim; ++i) EXPECT_EQ(d_qkv(r, i), 0.0f) << r << "," << i;
}

TEST(Attention, BitIdenticalOnOneAndTwoThreads) {
  const AttentionShape s{16, 45, 32};
  const DropoutConfig dropout{0.1f, true};
  std::vector<float> result[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    Rng rng(5);
    RowMatrix qkv = RandomMatrix(s.rows(), 3 * s.dim, rng);
    RowMatrix d_out = RandomMatrix(s.rows(), s.dim, rng);
    RowMatrix out(s.rows(), s.dim), d_qkv(s.rows(), 3 * s.dim);
    std::vector<int> valid;
    for (int b = 0; b < s.batch; ++b) valid.push_back(1 + (b * 7) % s.seq_len);
    const auto mask = LeftPadMask(valid, s.seq_len);
    AttentionCache cache = MakeAttentionCache(s.rows(), s.seq_len);
    AttentionForward(s, View(qkv), mask, dropout, 9, View(out), cache);
    AttentionBackward(s, View(qkv), dropout, View(d_out), cache, View(d_qkv));
    auto& r = result[threads - 1];
    r.assign(out.data(), out.data() + out.size());
    r.insert(r.end(), d_qkv.data(), d_qkv.data() + d_qkv.size());
  }
  EXPECT_TRUE(testing::BitEqual(result[0], result[1]));
}

TEST(Attention, RejectsCallsBeyondCacheOrWrongMask) {
  const AttentionShape s{2, 4, 3};
  RowMatrix qkv = RowMatrix::Zero(8, 9), out(8, 3);
  AttentionCache small = MakeAttentionCache(8, 3);
  EXPECT_THROW(AttentionForward(s, View(qkv), {}, {}, 0, View(out), small), Error);
  AttentionCache cache = MakeAttentionCache(8, 4);
  const std::vector<uint8_t> mask(5, 1);
  EXPECT_THROW(AttentionForward(s, View(qkv), mask, {}, 0, View(out), cache), Error);
}

}  // namespace
}  // namespace apb::nn
