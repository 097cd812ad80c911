// A checkpoint of many learners (tasks) split over MPI ranks, each rank holding the state of a
// contiguous block of them. Where learner-indexed state is written, it is marked with the
// attribute `learners`:
//   "rows"    on a dataset whose dimension 0 runs over the learners, learner-major (each learner
//             owns dim0 / learners consecutive rows: its RNG, its critic's slice, its envs);
//   "groups"  on a group whose children are named by learner index "0", "1", ... (replay);
//   "rank0"   on a dataset that is a value of rank 0's learners alone (the progress line's loss).
// Everything unmarked is shared: every rank holds the same bytes, and merging checks that.
// MergeLearnerBlocks builds from the ranks' parts the file one process would have written,
// and ExtractLearnerBlock cuts a rank's part out of any such file: so a checkpoint written by
// R ranks resumes with one process or with any other number of ranks.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "storage/hdf5.h"

namespace apb::storage {

void MarkLearnerRows(h5::File& f, const std::string& dataset);
void MarkLearnerGroups(h5::File& f, const std::string& group);
void MarkRankZero(h5::File& f, const std::string& dataset);
// Whether any dataset or group carries a mark (files of apb before the marks carry none).
bool HasLearnerMarks(const h5::File& f);

class LearnerBlockMerger {
 public:
  // out: an empty writable file, filled as parts come; total: the learners of all parts.
  LearnerBlockMerger(h5::File* out, int64_t total);
  // The part of learners [first, first + count); parts come in learner order. Throws, naming
  // the part's file, when its datasets, shapes or shared values do not fit the earlier parts.
  void Add(const h5::File& part, int64_t first, int64_t count);
  // Writes the learner-row datasets; throws unless the parts covered every learner.
  void Finish();

 private:
  struct Rows {
    std::string type;
    h5::Shape shape;  // dim 0 grows as parts come
    std::vector<std::byte> bytes;
  };
  h5::File* out_;
  int64_t total_, next_ = 0;
  std::vector<std::string> shared_;  // the first part's shared datasets, in name order
  std::map<std::string, Rows> rows_;
};

// Writes into `out` (an empty writable file) the part of `whole` (written for `total`
// learners) that holds learners [first, first + count), as one process of those learners
// alone would have written it. Throws naming `whole` where a marked dataset does not divide
// over the learners.
void ExtractLearnerBlock(const h5::File& whole, int64_t total, int64_t first, int64_t count,
                         h5::File* out);

}  // namespace apb::storage
