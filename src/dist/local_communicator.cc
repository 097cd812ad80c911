#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "common/error.h"
#include "dist/communicator.h"

namespace apb::dist {
namespace {

class LocalCommunicator : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void TreeSumAll(std::span<const float> local, int64_t part_size, int64_t n_parts,
                  std::span<float> out) override {
    if (static_cast<int64_t>(local.size()) != n_parts * part_size)
      throw Error("tree sum: " + std::to_string(local.size()) + " values for " +
                  std::to_string(n_parts) + " parts of " + std::to_string(part_size));
    TreeSumRange(local, 0, part_size, 0, n_parts, out, scratch_);
  }
  void TreeSumAllRanges(std::span<const float> local, int64_t part_size,
                        std::span<const int64_t> starts, std::span<float> out) override {
    CheckPartRanges(starts, 1, 0, local.size(), part_size);
    TreeSumRange(local, 0, part_size, 0, starts[1], out, scratch_);
  }
  std::vector<double> GatherToRoot(std::span<const double> local) override {
    return {local.begin(), local.end()};
  }
  std::vector<float> GatherToRoot(std::span<const float> local) override {
    return {local.begin(), local.end()};
  }
  void Broadcast(std::span<std::byte>) override {}
  void Barrier() override {}
  void SendBytes(int, std::span<const std::byte>) override { APB_CHECK(false); }
  std::vector<std::byte> ReceiveBytes(int) override {
    APB_CHECK(false);
    return {};
  }
  [[noreturn]] void ReportFatal(const std::string& message) override {
    std::fprintf(stderr, "%s\n", message.c_str());
    std::exit(1);
  }

 private:
  std::vector<float> scratch_;
};

}  // namespace

void CheckPartRanges(std::span<const int64_t> starts, int ranks, int rank, size_t local_size,
                     int64_t part_size) {
  const auto text = [](int64_t v) { return std::to_string(v); };
  if (static_cast<int64_t>(starts.size()) != ranks + 1 || starts[0] != 0 || part_size < 1)
    throw Error("tree sum: " + text(starts.size()) + " part-range starts for " + text(ranks) +
                " ranks (want ranks + 1, from 0), part size " + text(part_size));
  for (int r = 0; r < ranks; ++r)
    if (starts[r + 1] < starts[r])
      throw Error("tree sum: part-range starts fall at rank " + text(r));
  if (starts[ranks] < 1) throw Error("tree sum: no parts");
  const int64_t held = starts[rank + 1] - starts[rank];
  if (static_cast<int64_t>(local_size) != held * part_size)
    throw Error("tree sum: rank " + text(rank) + " holds " + text(local_size) + " values for " +
                text(held) + " parts of " + text(part_size));
}

std::unique_ptr<Communicator> MakeLocalCommunicator() {
  return std::make_unique<LocalCommunicator>();
}

bool LaunchedByMpirun() {
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"})
    if (std::getenv(var) != nullptr) return true;
  return false;
}

#ifndef APB_WITH_MPI
std::unique_ptr<Communicator> MakeWorldCommunicator(int*, char***) {
  if (LaunchedByMpirun())
    throw Error("started by mpirun, but this apb was built without MPI (install libopenmpi-dev "
                "and rebuild: scripts/setup, then cmake)");
  return MakeLocalCommunicator();
}
#endif

}  // namespace apb::dist
