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
