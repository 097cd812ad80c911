// Saving and loading named ParamSets, optionally with their Adam state, to one HDF5 file.
// Layout (format "apb-checkpoint", version kCheckpointFormatVersion, attributes on "/"):
//   /<entry>/params/<tensor>      float, the tensor's shape
//   /<entry>/adam/m/<tensor>      float, the tensor's shape (first moment)
//   /<entry>/adam/v/<tensor>      float, the tensor's shape (second moment)
//   /<entry>/adam/step/<group>    int64 (1)
// Loading checks the version, every name and shape, the checksums and finiteness, and changes
// nothing unless the whole load succeeds; errors name the file and the dataset.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "nn/adam.h"
#include "nn/params.h"

namespace apb::h5 {
class File;
}

namespace apb::storage {

inline constexpr int64_t kCheckpointFormatVersion = 1;
inline constexpr const char* kCheckpointFormat = "apb-checkpoint";

struct CheckpointEntry {
  std::string name;             // e.g. "actor", "critic", "actor_target"
  nn::ParamSet* params = nullptr;   // required
  nn::Adam* adam = nullptr;         // optional: its moments and step counts travel too
  // For checkpoints split over MPI ranks (storage/learner_blocks.h): the tensors of every
  // group but shared_group are stacked over the learners (dimension 0), and so are the
  // per-task Adam step counts; these are marked as learner rows.
  bool stacked_over_learners = false;
  int shared_group = -1;
};

// Writes `path` + ".tmp" and renames it to `path`, so a crash mid-write leaves any previous
// checkpoint at `path` intact.
void SaveCheckpoint(const std::string& path, std::span<const CheckpointEntry> entries);

// Loads every entry; with `groups` non-empty, only the tensors (and Adam state) of parameter
// groups with those names (e.g. {"backbone"} to load a meta-trained backbone into a
// one-task policy).
void LoadCheckpoint(const std::string& path, std::span<const CheckpointEntry> entries,
                    const std::vector<std::string>& groups = {});

// The format attributes of SaveCheckpoint, for files that add their own attributes (policy.h5).
void WriteCheckpointHeader(h5::File& file);
// The same layout inside an already open file, for files that hold more than parameters (the
// training-run checkpoints of rl/run_checkpoint.h). Reading is all-or-nothing as above.
void WriteCheckpointEntries(h5::File& file, std::span<const CheckpointEntry> entries);
void ReadCheckpointEntries(const h5::File& file, std::span<const CheckpointEntry> entries,
                           const std::vector<std::string>& groups = {});

}  // namespace apb::storage
