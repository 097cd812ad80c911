#include "dist/tree_sum.h"

#include <algorithm>

#include "common/error.h"

namespace apb::dist {
namespace {

// Sums [lo, hi) into out; scratch holds one part per tree level below `level`.
void SumNode(const float* parts, int64_t first, int64_t part_size, int64_t lo, int64_t hi,
             float* out, float* scratch) {
  if (hi - lo == 1) {
    std::copy_n(parts + (lo - first) * part_size, part_size, out);
    return;
  }
  const int64_t mid = TreeMid(lo, hi);
  SumNode(parts, first, part_size, lo, mid, out, scratch);
  SumNode(parts, first, part_size, mid, hi, scratch, scratch + part_size);
  for (int64_t i = 0; i < part_size; ++i) out[i] += scratch[i];
}

int TreeDepth(int64_t n) {
  int depth = 0;
  while (n > 1) {
    n = n - n / 2;  // the larger half, the right child's size
    ++depth;
  }
  return depth;
}

}  // namespace

Block BlockOfRank(int rank, int ranks, int64_t n) {
  APB_CHECK(ranks >= 1 && rank >= 0 && rank < ranks);
  return {rank * n / ranks, (rank + 1) * n / ranks};
}

int RankOfItem(int64_t i, int ranks, int64_t n) {
  APB_CHECK(i >= 0 && i < n);
  // the largest r with r n / ranks <= i
  int r = static_cast<int>(((i + 1) * ranks - 1) / n);
  while (BlockOfRank(r, ranks, n).lo > i) --r;
  while (BlockOfRank(r, ranks, n).hi <= i) ++r;
  return r;
}

void TreeSumRange(std::span<const float> parts, int64_t first, int64_t part_size, int64_t lo,
                  int64_t hi, std::span<float> out, std::vector<float>& scratch) {
  const int64_t held = part_size > 0 ? static_cast<int64_t>(parts.size()) / part_size : 0;
  APB_CHECK(part_size >= 1 && lo >= first && lo < hi && hi <= first + held);
  APB_CHECK(static_cast<int64_t>(out.size()) == part_size);
  const size_t need = static_cast<size_t>(TreeDepth(hi - lo) * part_size);
  if (scratch.size() < need) scratch.resize(need);
  SumNode(parts.data(), first, part_size, lo, hi, out.data(), scratch.data());
}

void TreeSum(std::span<const float> parts, int64_t part_size, std::span<float> out) {
  if (part_size < 1 || parts.empty() || parts.size() % part_size != 0)
    throw Error("tree sum: " + std::to_string(parts.size()) + " values are not whole parts of " +
                std::to_string(part_size));
  std::vector<float> scratch;
  TreeSumRange(parts, 0, part_size, 0, static_cast<int64_t>(parts.size()) / part_size, out,
               scratch);
}

}  // namespace apb::dist
