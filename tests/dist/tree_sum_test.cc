#include "dist/tree_sum.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "common/error.h"
#include "common/expect_error.h"
#include "common/rng.h"
#include "dist/communicator.h"

namespace apb::dist {
namespace {

TEST(BlockOfRank, ContiguousBlocksCoverEveryItemOnce) {
  for (int64_t n : {1, 2, 5, 7, 30, 31}) {
    for (int ranks = 1; ranks <= n && ranks <= 8; ++ranks) {
      int64_t next = 0;
      for (int r = 0; r < ranks; ++r) {
        const Block b = BlockOfRank(r, ranks, n);
        EXPECT_EQ(b.lo, next);
        EXPECT_GE(b.size(), 1) << "n " << n << " ranks " << ranks;
        for (int64_t i = b.lo; i < b.hi; ++i) EXPECT_EQ(RankOfItem(i, ranks, n), r);
        next = b.hi;
      }
      EXPECT_EQ(next, n);
    }
  }
}

TEST(TreeSum, AddsInTheFixedTreeOrder) {
  // Three parts: p0 + (p1 + p2). Left to right would give (1e8 - 1e8) + 1 = 1; in the tree
  // -1e8 + 1 rounds back to -1e8 in float (spacing 8), so the sum is 0.
  const std::vector<float> parts = {1e8f, -1e8f, 1.0f};
  std::vector<float> out(1);
  TreeSum(parts, 1, out);
  EXPECT_EQ(out[0], 0.0f);
  // Four parts: (p0 + p1) + (p2 + p3) = 1 + 0.
  const std::vector<float> four = {1e8f, -1e8f, 1.0f, -1.0f, /*second column*/};
  TreeSum(four, 1, out);
  EXPECT_EQ(out[0], 0.0f);
  const std::vector<float> four_b = {1e8f, 1.0f, -1e8f, 0.0f};  // (1e8 + 1) + (-1e8) = 0
  TreeSum(four_b, 1, out);
  EXPECT_EQ(out[0], 0.0f);
}

TEST(TreeSum, SumsEveryColumnOfSeveralParts) {
  const std::vector<float> parts = {1, 2, 3, 10, 20, 30, 100, 200, 300, 1000, 2000, 3000, 5, 6, 7};
  std::vector<float> out(3);
  TreeSum(parts, 3, out);
  EXPECT_EQ(out, (std::vector<float>{1116, 2228, 3340}));
}

TEST(TreeSum, ASplitAtTheTreeMidpointGivesTheSameBits) {
  Rng rng(5);
  const int64_t n = 30, size = 17;
  std::vector<float> parts(n * size);
  for (float& v : parts) v = static_cast<float>(rng.Normal() * std::exp(8 * rng.Uniform()));
  std::vector<float> whole(size), left(size), right(size), scratch;
  TreeSum(parts, size, whole);
  const int64_t mid = TreeMid(0, n);
  TreeSumRange(parts, 0, size, 0, mid, left, scratch);
  // the right half held on its own, as another rank would hold it
  std::vector<float> right_parts(parts.begin() + mid * size, parts.end());
  TreeSumRange(right_parts, mid, size, mid, n, right, scratch);
  for (int64_t i = 0; i < size; ++i) left[i] += right[i];
  EXPECT_EQ(std::memcmp(left.data(), whole.data(), size * sizeof(float)), 0);
}

TEST(TreeSum, RefusesValuesThatAreNotWholeParts) {
  const std::vector<float> parts(7);
  std::vector<float> out(3);
  EXPECT_THROW(TreeSum(parts, 3, out), Error);
}

TEST(LocalCommunicator, IsOneRankThatSumsLocally) {
  auto comm = MakeLocalCommunicator();
  EXPECT_EQ(comm->rank(), 0);
  EXPECT_EQ(comm->size(), 1);
  const std::vector<float> parts = {1e8f, -1e8f, 1.0f};
  std::vector<float> out(1);
  comm->TreeSumAll(parts, 1, 3, out);
  EXPECT_EQ(out[0], 0.0f);
  EXPECT_THROW(comm->TreeSumAll(parts, 1, 4, out), Error);
  const std::vector<double> values = {1.5, 2.5};
  EXPECT_EQ(comm->GatherToRoot(values), values);
}

// ---- parts on uneven blocks (TreeSumAllRanges) ----

TEST(LocalCommunicator, SumsPartRangesOverTheTree) {
  auto comm = MakeLocalCommunicator();
  // the tree's 1e8 + (-1e8 + 1) = 0 in floats, where left to right would give 1
  const std::vector<float> parts = {1e8f, -1e8f, 1.0f};
  std::vector<float> out(1);
  const std::vector<int64_t> starts = {0, 3};
  comm->TreeSumAllRanges(parts, 1, starts, out);
  EXPECT_EQ(out[0], 0.0f);
  apb::testing::ExpectErrorMentions(
      [&] { comm->TreeSumAllRanges(parts, 1, std::vector<int64_t>{0, 2}, out); }, "holds 3 values");
  apb::testing::ExpectErrorMentions(
      [&] { comm->TreeSumAllRanges(parts, 1, std::vector<int64_t>{0, 1, 3}, out); },
      "starts for 1 ranks");
  apb::testing::ExpectErrorMentions(
      [&] { comm->TreeSumAllRanges({}, 1, std::vector<int64_t>{0, 0}, out); }, "no parts");
}

TEST(PartRanges, AreCheckedForEveryRank) {
  const std::vector<int64_t> starts = {0, 0, 4, 3};  // rank 1 ends before rank 2 starts
  apb::testing::ExpectErrorMentions([&] { CheckPartRanges(starts, 3, 0, 0, 2); }, "at rank 2");
  const std::vector<int64_t> good = {0, 0, 4, 5};  // rank 0 holds nothing
  CheckPartRanges(good, 3, 0, 0, 2);
  CheckPartRanges(good, 3, 1, 8, 2);
  apb::testing::ExpectErrorMentions([&] { CheckPartRanges(good, 3, 2, 4, 2); }, "rank 2 holds 4");
}

}  // namespace
}  // namespace apb::dist
