// A loop's checkpoint file written and read by every rank of a run together (collective over
// the communicator; one process: plain). The file is the one a single process would write:
// over R ranks each rank writes its part (its own learner indices) into an HDF5 file in memory
// and sends it to rank 0, which merges the parts (storage/learner_blocks.h) and writes `path`
// atomically; resuming, rank 0 opens `path`, checks it, and sends every rank the part cut out
// for its block, so a checkpoint of any rank count resumes with any other. `path` is rank 0's.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "dist/communicator.h"
#include "storage/hdf5.h"

namespace apb::rl {

// total: the learners (tasks) of the run, split over the ranks by dist::BlockOfRank.
// write_header writes the root attributes into the file (rank 0 only); write_state the state
// of this process's learners, marked as learner_blocks.h says.
void SaveRankCheckpoint(const std::string& path, dist::Communicator* comm, int64_t total,
                        const std::function<void(h5::File&)>& write_header,
                        const std::function<void(h5::File&)>& write_state);

// check(file) reads the header (rank 0 only; throws to refuse the file); read_state loads this
// process's part. Over several ranks, a file without learner marks (an older apb) is refused.
void LoadRankCheckpoint(const std::string& path, dist::Communicator* comm, int64_t total,
                        const std::function<void(const h5::File&)>& check,
                        const std::function<void(const h5::File&)>& read_state);

}  // namespace apb::rl
