#include "dist/tree_sum.h"

#include <algorithm>

#include <oneapi/tbb/parallel_for.h>

#include "common/error.h"

namespace apb::dist {
namespace {

// Columns per parallel job: every column's sum is its own tree, so any split of the columns
// gives the same bits.
constexpr int64_t kColumnsPerJob = 4096;

// Sums columns [c0, c0 + width) of the parts [lo, hi) into out (those columns); scratch holds
// one row of `width` per tree level.
void SumNode(const float* parts, int64_t first, int64_t part_size, int64_t c0, int64_t width,
             int64_t lo, int64_t hi, float* out, float* scratch) {
  if (hi - lo == 1) {
    std::copy_n(parts + (lo - first) * part_size + c0, width, out);
    return;
  }
  const int64_t mid = TreeMid(lo, hi);
  SumNode(parts, first, part_size, c0, width, lo, mid, out, scratch);
  SumNode(parts, first, part_size, c0, width, mid, hi, scratch, scratch + width);
  for (int64_t i = 0; i < width; ++i) out[i] += scratch[i];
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
  const int64_t jobs = (part_size + kColumnsPerJob - 1) / kColumnsPerJob;
  const int64_t per_job = TreeDepth(hi - lo) * kColumnsPerJob;  // one row per tree level
  if (static_cast<int64_t>(scratch.size()) < jobs * per_job) scratch.resize(jobs * per_job);
  tbb::parallel_for(int64_t{0}, jobs, [&](int64_t j) {
    const int64_t c0 = j * kColumnsPerJob, width = std::min(kColumnsPerJob, part_size - c0);
    SumNode(parts.data(), first, part_size, c0, width, lo, hi, out.data() + c0,
            scratch.data() + j * per_job);
  });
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
