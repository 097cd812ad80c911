// The sum of n equally sized parts (a gradient per task) over one fixed binary tree:
// sum[lo, hi) = sum[lo, mid) + sum[mid, hi) with mid = lo + (hi - lo) / 2, a leaf being the
// part itself. The tree depends on n only, so a run split over any number of processes, each
// holding a contiguous block of the parts, adds exactly the same floats in the same order as
// one process (dist/communicator.h): that is what makes a multi-process run bit-identical to a
// single-process one. A plain left-to-right sum could not be split that way without sending
// every part to one place.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace apb::dist {

// The tree's split point of [lo, hi), hi - lo >= 2.
inline int64_t TreeMid(int64_t lo, int64_t hi) { return lo + (hi - lo) / 2; }

// A contiguous block [lo, hi) of n items owned by one of `ranks` processes: rank r holds
// [r n / ranks, (r + 1) n / ranks). Every rank holds at least one item when ranks <= n.
struct Block {
  int64_t lo = 0, hi = 0;
  int64_t size() const { return hi - lo; }
};
Block BlockOfRank(int rank, int ranks, int64_t n);
// The rank whose block holds item i.
int RankOfItem(int64_t i, int ranks, int64_t n);

// Sums the parts [lo, hi) of `parts` (part k at parts[(k - first) * part_size], the span
// holding parts [first, first + parts.size() / part_size)) over the tree into out (part_size).
// Blocks of columns run in parallel; every column is its own tree, so the bits do not depend
// on the thread count. scratch: the caller's, grown on first use (about one part per tree
// level), so that repeated sums allocate nothing.
void TreeSumRange(std::span<const float> parts, int64_t first, int64_t part_size, int64_t lo,
                  int64_t hi, std::span<float> out, std::vector<float>& scratch);

// out (part_size) = the tree sum of all parts in parts (n * part_size, part k at k * part_size);
// allocates its scratch.
void TreeSum(std::span<const float> parts, int64_t part_size, std::span<float> out);

}  // namespace apb::dist
