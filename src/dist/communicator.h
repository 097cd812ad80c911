// The processes of one run and what they exchange. A run started by `mpirun -np R` has R ranks,
// each owning a contiguous block of the tasks (dist/tree_sum.h: BlockOfRank); a run started
// plainly has one rank and every call is local. Only what couples the tasks travels: the shared
// network's gradient (TreeSumAll, whose result has the bits of the one-process sum), and what
// rank 0 writes for everyone (Gather, Broadcast).
//
// Failure: an apb::Error on one rank must not leave the others waiting forever. Ranks report it
// through ReportFatal, which prints "rank K of R: message" and ends every rank of the run.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "dist/tree_sum.h"

namespace apb::dist {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;

  // out (part_size) on every rank = TreeSum of all n_parts parts, of which this rank holds
  // its block BlockOfRank(rank, size, n_parts) in local (block size x part_size). Throws
  // apb::Error when there are more ranks than parts.
  virtual void TreeSumAll(std::span<const float> local, int64_t part_size, int64_t n_parts,
                          std::span<float> out) = 0;
  // Every rank's values concatenated in rank order, on rank 0 (empty on the others).
  virtual std::vector<double> GatherToRoot(std::span<const double> local) = 0;
  virtual std::vector<float> GatherToRoot(std::span<const float> local) = 0;
  // Rank 0's bytes to every rank; data has the same size everywhere.
  virtual void Broadcast(std::span<std::byte> data) = 0;
  virtual void Barrier() = 0;
  // Point to point, for what only two ranks exchange (a checkpoint's part): `data` to rank
  // `to`, which takes it with ReceiveBytes(from). Any size; one process has no one to send to.
  virtual void SendBytes(int to, std::span<const std::byte> data) = 0;
  virtual std::vector<std::byte> ReceiveBytes(int from) = 0;
  // Prints "rank K of R: message" to stderr and ends the whole run with exit status 1.
  [[noreturn]] virtual void ReportFatal(const std::string& message) = 0;

  Block BlockOf(int64_t n) const { return BlockOfRank(rank(), size(), n); }

  // ---- parts on uneven blocks (PEARL's meta-batch slots, docs/distributed.md) ----
  // TreeSumAll where rank r holds the parts [starts[r], starts[r + 1]) rather than its
  // BlockOfRank: starts (size() + 1, the same on every rank) rises from 0 to n_parts, and a
  // rank may hold no part (local empty). out (part_size) on every rank = TreeSum of all parts,
  // the bits of the one-process sum. Throws apb::Error for starts or sizes that do not fit.
  virtual void TreeSumAllRanges(std::span<const float> local, int64_t part_size,
                                std::span<const int64_t> starts, std::span<float> out) = 0;
};

// apb::Error unless starts (ranks + 1) rises from 0 and local holds this rank's parts.
void CheckPartRanges(std::span<const int64_t> starts, int ranks, int rank, size_t local_size,
                     int64_t part_size);

// One process, no MPI.
std::unique_ptr<Communicator> MakeLocalCommunicator();

// The run's communicator: MPI's world when this process was started by mpirun (and apb was
// built with MPI), else the local one. Call once, first thing in main; the MPI one finalises
// MPI when destroyed. Throws apb::Error when started by mpirun but built without MPI.
std::unique_ptr<Communicator> MakeWorldCommunicator(int* argc, char*** argv);

// True when the environment says this process is one rank of an mpirun job.
bool LaunchedByMpirun();

}  // namespace apb::dist
