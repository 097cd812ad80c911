#include "rl/rank_checkpoint.h"

#include <filesystem>
#include <vector>

#include "common/error.h"
#include "storage/hdf5_atomic.h"
#include "storage/learner_blocks.h"

namespace apb::rl {
namespace {

std::string PartName(const std::string& path, int rank) {
  return path + " (rank " + std::to_string(rank) + "'s part)";
}

bool Distributed(const dist::Communicator* comm) { return comm != nullptr && comm->size() > 1; }

h5::File OpenChecked(const std::string& path,
                     const std::function<void(const h5::File&)>& check) {
  if (!std::filesystem::exists(path)) throw Error("checkpoint: " + path + " not found");
  h5::File f = h5::File::OpenReadOnly(path);
  check(f);
  return f;
}

}  // namespace

void SaveRankCheckpoint(const std::string& path, dist::Communicator* comm, int64_t total,
                        const std::function<void(h5::File&)>& write_header,
                        const std::function<void(h5::File&)>& write_state) {
  if (!Distributed(comm)) {
    h5::CreateAtomically(path, [&](h5::File& f) {
      write_header(f);
      write_state(f);
    });
    return;
  }
  h5::File mine = h5::File::CreateInMemory(PartName(path, comm->rank()));
  write_state(mine);
  if (comm->rank() > 0) {
    comm->SendBytes(0, mine.Image());
    return;
  }
  h5::CreateAtomically(path, [&](h5::File& f) {
    write_header(f);
    storage::LearnerBlockMerger merger(&f, total);
    for (int r = 0; r < comm->size(); ++r) {
      const dist::Block b = dist::BlockOfRank(r, comm->size(), total);
      if (r == 0) {
        merger.Add(mine, b.lo, b.size());
        continue;
      }
      const std::vector<std::byte> bytes = comm->ReceiveBytes(r);
      merger.Add(h5::File::OpenImage(bytes, PartName(path, r)), b.lo, b.size());
    }
    merger.Finish();
  });
}

void LoadRankCheckpoint(const std::string& path, dist::Communicator* comm, int64_t total,
                        const std::function<void(const h5::File&)>& check,
                        const std::function<void(const h5::File&)>& read_state) {
  if (!Distributed(comm)) {
    read_state(OpenChecked(path, check));
    return;
  }
  if (comm->rank() > 0) {
    const std::vector<std::byte> bytes = comm->ReceiveBytes(0);
    read_state(h5::File::OpenImage(bytes, PartName(path, comm->rank())));
    return;
  }
  const h5::File f = OpenChecked(path, check);
  if (!storage::HasLearnerMarks(f))
    f.Fail("/", "written by an apb that did not mark per-task state; resume it in one process "
                "(without mpirun)");
  auto part_of = [&](int r) {
    const dist::Block b = dist::BlockOfRank(r, comm->size(), total);
    h5::File part = h5::File::CreateInMemory(PartName(path, r));
    storage::ExtractLearnerBlock(f, total, b.lo, b.size(), &part);
    return part.Image();
  };
  for (int r = 1; r < comm->size(); ++r) comm->SendBytes(r, part_of(r));
  read_state(h5::File::OpenImage(part_of(0), PartName(path, 0)));
}

}  // namespace apb::rl
