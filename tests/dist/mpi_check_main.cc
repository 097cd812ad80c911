// Run under mpirun by ctest (tests/dist/CMakeLists.txt). `sum`: the multi-rank tree sum has
// the bits of the one-process sum for many part counts and sizes, more ranks than parts is
// refused, and the gather returns every rank's values in rank order. `fail`: the last rank
// fails while the others wait in a collective; the run must end (not hang) with the failing
// rank's message. Exit status 0 when every check passes.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "common/error.h"
#include "common/rng.h"
#include "dist/communicator.h"

namespace {

using apb::dist::Communicator;

bool CheckTreeSum(Communicator& comm, int64_t n, int64_t size) {
  apb::Rng rng(n * 1000 + size);  // every rank draws all parts, then keeps its block
  std::vector<float> all(n * size);
  for (float& v : all) v = static_cast<float>(rng.Normal() * std::exp(10 * rng.Uniform()));
  std::vector<float> expected(size), got(size);
  apb::dist::TreeSum(all, size, expected);
  const apb::dist::Block b = comm.BlockOf(n);
  std::vector<float> local(all.begin() + b.lo * size, all.begin() + b.hi * size);
  comm.TreeSumAll(local, size, n, got);
  if (std::memcmp(got.data(), expected.data(), size * sizeof(float)) == 0) return true;
  std::fprintf(stderr, "rank %d: tree sum of %lld parts of %lld differs from one process\n",
               comm.rank(), static_cast<long long>(n), static_cast<long long>(size));
  return false;
}

// ---- parts on uneven blocks: TreeSumAllRanges, ranks holding any number of parts, none too ----
bool CheckTreeSumRanges(Communicator& comm, int64_t n, int64_t size, uint64_t draw) {
  apb::Rng rng(draw * 7919 + n * 31 + size);  // the same parts and ranges on every rank
  std::vector<float> all(n * size);
  for (float& v : all) v = static_cast<float>(rng.Normal() * std::exp(10 * rng.Uniform()));
  std::vector<int64_t> starts(comm.size() + 1, 0);
  starts.back() = n;
  for (int r = 1; r < comm.size(); ++r) starts[r] = static_cast<int64_t>(rng.Below(n + 1));
  std::sort(starts.begin(), starts.end());
  std::vector<float> expected(size), got(size);
  apb::dist::TreeSum(all, size, expected);
  const int64_t lo = starts[comm.rank()], hi = starts[comm.rank() + 1];
  std::vector<float> local(all.begin() + lo * size, all.begin() + hi * size);
  comm.TreeSumAllRanges(local, size, starts, got);
  if (std::memcmp(got.data(), expected.data(), size * sizeof(float)) == 0) return true;
  std::fprintf(stderr, "rank %d: ranged tree sum of %lld parts of %lld (draw %llu) differs\n",
               comm.rank(), static_cast<long long>(n), static_cast<long long>(size),
               static_cast<unsigned long long>(draw));
  return false;
}

bool RunRangeChecks(Communicator& comm) {
  bool ok = true;
  for (uint64_t draw = 0; draw < 4; ++draw)
    for (int64_t n : {1, 2, 3, 5, 16, 31})
      for (int64_t size : {1, 7, 4099}) ok = CheckTreeSumRanges(comm, n, size, draw) && ok;
  return ok;
}

int RunSumChecks(Communicator& comm) {
  bool ok = true;
  for (int64_t n : {1, 2, 3, 4, 5, 7, 16, 30, 31, 64})
    for (int64_t size : {1, 7, 4099})
      if (n >= comm.size()) ok = CheckTreeSum(comm, n, size) && ok;
  if (comm.size() > 1) {  // every rank must refuse, or the others would wait forever
    std::vector<float> out(1), none;
    try {
      comm.TreeSumAll(none, 1, comm.size() - 1, out);
      ok = false;
      std::fprintf(stderr, "rank %d: more ranks than parts was accepted\n", comm.rank());
    } catch (const apb::Error&) {
    }
  }
  const apb::dist::Block b = comm.BlockOf(30);
  std::vector<double> mine;
  for (int64_t i = b.lo; i < b.hi; ++i) mine.push_back(static_cast<double>(i));
  const std::vector<double> gathered = comm.GatherToRoot(mine);
  if (comm.rank() == 0) {
    bool in_order = gathered.size() == 30;
    for (size_t i = 0; in_order && i < gathered.size(); ++i) in_order = gathered[i] == i;
    if (!in_order) std::fprintf(stderr, "rank 0: gather is not in rank order\n");
    ok = ok && in_order;
  }
  ok = RunRangeChecks(comm) && ok;
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  auto comm = apb::dist::MakeWorldCommunicator(&argc, &argv);
  const std::string mode = argc > 1 ? argv[1] : "sum";
  try {
    if (mode == "fail") {
      if (comm->rank() == comm->size() - 1) throw apb::Error("deliberate failure");
      std::vector<float> part(1, 1.0f), out(1);
      comm->TreeSumAll(part, 1, comm->size(), out);  // waits for the failed rank
      return 0;
    }
    const int status = RunSumChecks(*comm);
    if (comm->rank() == 0 && status == 0) std::printf("tree sum checks passed on %d ranks\n", comm->size());
    return status;
  } catch (const apb::Error& e) {
    comm->ReportFatal(e.what());
  }
}
