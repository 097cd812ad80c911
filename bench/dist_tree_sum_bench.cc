// The cost of the shared backbone's gradient reduction across MPI ranks (dist/communicator.h):
// TreeSumAll of n_parts per-task gradients of part_size floats, against the one-process tree
// sum of the same parts measured in the same program. Run under mpirun:
//   mpirun -np R bench/dist_tree_sum_bench [n_parts, default 30] [part_size, default 71942]
//       [repetitions, default 200]
// Prints the median time per reduction on rank 0. 71942 floats is the cheetah backbone
// (17 -> 256 -> 256 -> 6).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "common/rng.h"
#include "dist/communicator.h"

namespace {

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  auto comm = apb::dist::MakeWorldCommunicator(&argc, &argv);
  const int64_t n_parts = argc > 1 ? std::atoll(argv[1]) : 30;
  const int64_t part_size = argc > 2 ? std::atoll(argv[2]) : 71942;
  const int reps = argc > 3 ? std::atoi(argv[3]) : 200;
  const apb::dist::Block b = comm->BlockOf(n_parts);
  apb::Rng rng(1);
  std::vector<float> all(n_parts * part_size);
  for (float& v : all) v = static_cast<float>(rng.Normal());
  const std::vector<float> local(all.begin() + b.lo * part_size, all.begin() + b.hi * part_size);
  std::vector<float> out(part_size);
  std::vector<double> reduce_s, local_s;
  using Clock = std::chrono::steady_clock;
  for (int r = 0; r < reps; ++r) {  // interleaved: the reduction, then this rank's own sum
    comm->Barrier();
    auto t0 = Clock::now();
    comm->TreeSumAll(local, part_size, n_parts, out);
    reduce_s.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    t0 = Clock::now();
    apb::dist::TreeSum(local, part_size, out);
    local_s.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
  }
  if (comm->rank() == 0) {
    std::printf("ranks=%d parts=%lld part_floats=%lld reduce_ms_median=%.4f "
                "local_block_sum_ms_median=%.4f\n",
                comm->size(), static_cast<long long>(n_parts), static_cast<long long>(part_size),
                1e3 * Median(reduce_s), 1e3 * Median(local_s));
  }
  return 0;
}
