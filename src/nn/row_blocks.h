// The parallel loop of the per-row kernels with broadcast operands (diag_gaussian, gaussian_kl,
// tanh_gaussian): an operand with src_rows rows serves rows / src_rows consecutive rows (per
// row, per task, or shared), and the gradient of a broadcast row sums those rows in order. Row
// blocks are whole multiples of the largest such run, so no two blocks write one broadcast row
// and the sums have a fixed order: the same bits on any thread count.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <string>

#include "common/error.h"
#include "nn/tensor.h"

namespace apb::nn::internal {

// The row of an operand with src_rows rows that row r of rows reads.
inline int64_t SourceRow(int64_t r, int64_t rows, int64_t src_rows) {
  return r / (rows / src_rows);
}

// Throws apb::Error naming `what` unless v is (rows x cols); a null view passes (a skipped
// gradient output).
inline void CheckOptional(const char* what, ConstMatrixView v, int64_t rows, int64_t cols) {
  if (v.data != nullptr) CheckShape(what, v, rows, cols);
}

// The largest run of rows that share one row of an operand: rows / min(src_rows). Every src
// count must be positive, divide rows, and divide every larger src count (apb::Error naming
// `what` otherwise), so that runs nest.
inline int64_t SharedRun(const char* what, int64_t rows, std::initializer_list<int64_t> src_rows) {
  int64_t fewest = rows;
  for (int64_t s : src_rows) {
    if (s <= 0 || rows % s != 0) {
      throw Error(std::string("nn: ") + what + ": an operand of " + std::to_string(s) +
                  " rows cannot broadcast over " + std::to_string(rows) + " rows");
    }
    fewest = std::min(fewest, s);
  }
  for (int64_t s : src_rows) {
    if (s % fewest != 0) {
      throw Error(std::string("nn: ") + what + ": operands of " + std::to_string(s) + " and " +
                  std::to_string(fewest) + " rows do not nest");
    }
  }
  return rows / std::max<int64_t>(fewest, 1);
}

// fn(r0, r1) over blocks [r0, r1) of rows, each a whole number of runs of `run` rows, in
// parallel once there are more than ~kRowGrain rows.
template <class Fn>
void ForRowBlocks(int64_t rows, int64_t run, Fn&& fn) {
  constexpr int64_t kRowGrain = 256;
  if (rows <= 0) return;
  const int64_t runs = rows / run;
  const int64_t grain = std::max<int64_t>(1, kRowGrain / run);
  if (runs <= grain) return fn(int64_t{0}, rows);
  tbb::parallel_for(
      tbb::blocked_range<int64_t>(0, runs, grain),
      [&](const tbb::blocked_range<int64_t>& r) { fn(r.begin() * run, r.end() * run); });
}

// Sums the contributions of consecutive rows to column j of a broadcast gradient row in double,
// adding each run's total once into the float output: a shared log-std summed over 10^5 rows
// keeps double precision, in a fixed order. A null output ignores everything.
class BroadcastSum {
 public:
  BroadcastSum(MatrixView out, int64_t rows, int64_t j) : out_(out), rows_(rows), j_(j) {}
  ~BroadcastSum() { Flush(); }
  BroadcastSum(const BroadcastSum&) = delete;
  BroadcastSum& operator=(const BroadcastSum&) = delete;
  // Row r (of rows) contributes v to the row of out it reads; rows come in increasing order.
  void Add(int64_t r, double v) {
    if (out_.data == nullptr) return;
    const int64_t src = SourceRow(r, rows_, out_.rows);
    if (src != src_) {
      Flush();
      src_ = src;
    }
    sum_ += v;
  }

 private:
  void Flush() {
    if (src_ >= 0) out_.Row(src_)[j_] += static_cast<float>(sum_);
    sum_ = 0;
  }
  MatrixView out_;
  int64_t rows_, j_;
  int64_t src_ = -1;
  double sum_ = 0;
};

}  // namespace apb::nn::internal
