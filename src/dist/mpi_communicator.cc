// The MPI communicator (built when CMake finds MPI: APB_WITH_MPI). Only the main thread of
// each rank calls MPI (oneTBB's workers never do), hence MPI_THREAD_FUNNELED.
#include <mpi.h>

#include <algorithm>
#include <cstdio>

#include "common/error.h"
#include "dist/communicator.h"

namespace apb::dist {
namespace {

class MpiCommunicator : public Communicator {
 public:
  MpiCommunicator(int* argc, char*** argv) {
    int provided = 0;
    MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiCommunicator() override { MPI_Finalize(); }

  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void TreeSumAll(std::span<const float> local, int64_t part_size, int64_t n_parts,
                  std::span<float> out) override {
    if (n_parts < size_)
      throw Error("tree sum: " + std::to_string(size_) + " ranks for " +
                  std::to_string(n_parts) + " tasks; run at most one rank per task");
    starts_.resize(size_ + 1);
    for (int r = 0; r < size_; ++r) starts_[r] = BlockOfRank(r, size_, n_parts).lo;
    starts_[size_] = n_parts;
    SumAll(local, part_size, out);
  }

  void TreeSumAllRanges(std::span<const float> local, int64_t part_size,
                        std::span<const int64_t> starts, std::span<float> out) override {
    CheckPartRanges(starts, size_, rank_, local.size(), part_size);
    starts_.assign(starts.begin(), starts.end());
    SumAll(local, part_size, out);
  }

  std::vector<double> GatherToRoot(std::span<const double> local) override {
    return Gather(local, MPI_DOUBLE);
  }
  std::vector<float> GatherToRoot(std::span<const float> local) override {
    return Gather(local, MPI_FLOAT);
  }

  void Broadcast(std::span<std::byte> data) override {
    MPI_Bcast(data.data(), static_cast<int>(data.size()), MPI_BYTE, 0, MPI_COMM_WORLD);
  }
  void Barrier() override { MPI_Barrier(MPI_COMM_WORLD); }

  // The size first, then pieces of at most 1 GiB (MPI counts are ints).
  void SendBytes(int to, std::span<const std::byte> data) override {
    APB_CHECK(to >= 0 && to < size_ && to != rank_);
    uint64_t size = data.size();
    MPI_Send(&size, 1, MPI_UINT64_T, to, kBytesTag, MPI_COMM_WORLD);
    for (size_t at = 0; at < data.size(); at += kPiece) {
      const int n = static_cast<int>(std::min(kPiece, data.size() - at));
      MPI_Send(data.data() + at, n, MPI_BYTE, to, kBytesTag, MPI_COMM_WORLD);
    }
  }
  std::vector<std::byte> ReceiveBytes(int from) override {
    APB_CHECK(from >= 0 && from < size_ && from != rank_);
    uint64_t size = 0;
    MPI_Recv(&size, 1, MPI_UINT64_T, from, kBytesTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    std::vector<std::byte> data(size);
    for (size_t at = 0; at < data.size(); at += kPiece) {
      const int n = static_cast<int>(std::min(kPiece, data.size() - at));
      MPI_Recv(data.data() + at, n, MPI_BYTE, from, kBytesTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    }
    return data;
  }

  [[noreturn]] void ReportFatal(const std::string& message) override {
    std::fprintf(stderr, "rank %d of %d: %s\n", rank_, size_, message.c_str());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, 1);
    std::abort();  // MPI_Abort does not return
  }

 private:
  template <class T>
  std::vector<T> Gather(std::span<const T> local, MPI_Datatype type) {
    const int n = static_cast<int>(local.size());
    std::vector<int> counts(rank_ == 0 ? size_ : 0), offsets(counts.size());
    MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    int total = 0;
    for (size_t r = 0; r < counts.size(); ++r) {
      offsets[r] = total;
      total += counts[r];
    }
    std::vector<T> all(total);
    MPI_Gatherv(local.data(), n, type, all.data(), counts.data(), offsets.data(), type, 0,
                MPI_COMM_WORLD);
    return all;
  }

  // The tree sum over the parts [starts_[r], starts_[r + 1]) of every rank r; the holder of
  // part 0 ends with the root and broadcasts it.
  void SumAll(std::span<const float> local, int64_t part_size, std::span<float> out) {
    n_parts_ = starts_.back();
    block_ = {starts_[rank_], starts_[rank_ + 1]};
    if (static_cast<int64_t>(local.size()) != block_.size() * part_size)
      throw Error("tree sum: rank " + std::to_string(rank_) + " holds " +
                  std::to_string(local.size()) + " values for " +
                  std::to_string(block_.size()) + " parts of " + std::to_string(part_size));
    APB_CHECK(static_cast<int64_t>(out.size()) == part_size);
    local_ = local;
    part_size_ = part_size;
    int depth = 0;
    for (int64_t n = n_parts_; n > 1; n -= n / 2) ++depth;
    levels_.resize(static_cast<size_t>(depth + 1) * part_size);
    const int root = Owner(0);
    const bool held = SumNode(0, n_parts_, out.data(), 0);
    APB_CHECK(held == (rank_ == root));
    MPI_Bcast(out.data(), static_cast<int>(part_size), MPI_FLOAT, root, MPI_COMM_WORLD);
  }

  // The rank whose parts hold part i: the last r with starts_[r] <= i (ranks holding no part
  // share their start with the next rank).
  int Owner(int64_t i) const {
    const auto after = std::upper_bound(starts_.begin(), starts_.end(), i);
    return static_cast<int>(after - starts_.begin()) - 1;
  }

  // Node [lo, hi) of the tree, computed where this rank takes part; returns whether this rank
  // holds its value (in out): the owner of part lo does. The right child's holder (the owner
  // of mid) sends it to the left child's. Every rank walks the nodes in the same depth-first
  // order and the two holders of a node own disjoint blocks, so the blocking sends and
  // receives always meet.
  bool SumNode(int64_t lo, int64_t hi, float* out, int level) {
    if (block_.size() == 0 || hi <= block_.lo || lo >= block_.hi) return false;
    if (lo >= block_.lo && hi <= block_.hi) {
      TreeSumRange(local_, block_.lo, part_size_, lo, hi, {out, size_t(part_size_)}, scratch_);
      return true;
    }
    const int64_t mid = TreeMid(lo, hi);
    float* right = levels_.data() + static_cast<size_t>(level) * part_size_;
    const bool have_left = SumNode(lo, mid, out, level + 1);
    const bool have_right = SumNode(mid, hi, right, level + 1);
    const int left_holder = Owner(lo);
    const int right_holder = Owner(mid);
    if (right_holder == rank_ && left_holder != rank_) {
      APB_CHECK(have_right);
      MPI_Send(right, static_cast<int>(part_size_), MPI_FLOAT, left_holder, kTag, MPI_COMM_WORLD);
    }
    if (left_holder != rank_) return false;
    APB_CHECK(have_left);
    if (right_holder != rank_)
      MPI_Recv(right, static_cast<int>(part_size_), MPI_FLOAT, right_holder, kTag,
               MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    for (int64_t i = 0; i < part_size_; ++i) out[i] += right[i];
    return true;
  }

  static constexpr int kTag = 17, kBytesTag = 18;
  static constexpr size_t kPiece = size_t{1} << 30;
  int rank_ = 0, size_ = 1;
  Block block_;
  std::span<const float> local_;
  int64_t part_size_ = 0, n_parts_ = 0;
  std::vector<int64_t> starts_;  // (size + 1) the first part of every rank, then n_parts
  std::vector<float> levels_, scratch_;  // one part per tree level; TreeSumRange's
};

}  // namespace

std::unique_ptr<Communicator> MakeWorldCommunicator(int* argc, char*** argv) {
  if (!LaunchedByMpirun()) return MakeLocalCommunicator();
  return std::make_unique<MpiCommunicator>(argc, argv);
}

}  // namespace apb::dist
