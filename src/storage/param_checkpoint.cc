#include "storage/param_checkpoint.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/error.h"
#include "storage/finite.h"
#include "storage/hdf5.h"
#include "storage/hdf5_atomic.h"
#include "storage/learner_blocks.h"

namespace apb::storage {
namespace {

h5::Shape ToShape(const std::vector<int64_t>& shape) {
  return h5::Shape(shape.begin(), shape.end());
}

bool Selected(const std::vector<std::string>& groups, const std::string& group) {
  return groups.empty() || std::find(groups.begin(), groups.end(), group) != groups.end();
}

// A value read from the file, applied only once everything has been read and checked.
struct Staged {
  float* dst;
  std::vector<float> data;
};

void ReadTensor(const h5::File& file, const std::string& name, const nn::TensorInfo& t, float* dst,
                bool check_finite, std::vector<Staged>& staged) {
  std::vector<float> data(t.size);
  file.Read<float>(name, ToShape(t.shape), std::span<float>(data));
  if (check_finite && !AllFinite(data)) {
    file.Fail(name, "holds non-finite values (corrupt data)");
  }
  staged.push_back({dst, std::move(data)});
}

// An Adam's step counts of one entry, read and checked before anything is applied.
struct StagedSteps {
  std::vector<std::pair<int, int64_t>> group;              // (group, count)
  std::vector<std::pair<int, std::vector<int64_t>>> task;  // (group, per-task counts)
};

void StageEntry(const h5::File& file, const CheckpointEntry& e,
                const std::vector<std::string>& groups, std::vector<Staged>& staged,
                StagedSteps& steps) {
  const nn::ParamSet& p = *e.params;
  for (const nn::TensorInfo& t : p.tensors()) {
    if (!Selected(groups, p.groups()[t.group].name)) continue;
    ReadTensor(file, e.name + "/params/" + t.name, t, e.params->values().data() + t.offset,
               true, staged);
    if (e.adam == nullptr) continue;
    ReadTensor(file, e.name + "/adam/m/" + t.name, t, e.adam->m().data() + t.offset, true,
               staged);
    ReadTensor(file, e.name + "/adam/v/" + t.name, t, e.adam->v().data() + t.offset, true,
               staged);
  }
  if (e.adam == nullptr) return;
  for (size_t g = 0; g < p.groups().size(); ++g) {
    if (!Selected(groups, p.groups()[g].name)) continue;
    const std::string name = e.name + "/adam/step/" + p.groups()[g].name;
    int64_t step = 0;
    file.Read<int64_t>(name, {1}, std::span<int64_t>(&step, 1));
    if (step < 0) file.Fail(name, "negative Adam step count (corrupt data)");
    steps.group.emplace_back(static_cast<int>(g), step);
    const size_t tasks = e.adam->task_steps(static_cast<int>(g)).size();
    if (tasks == 0) continue;
    const std::string task_name = e.name + "/adam/task_steps/" + p.groups()[g].name;
    std::vector<int64_t> counts(tasks);
    file.Read<int64_t>(task_name, {tasks}, std::span<int64_t>(counts));
    for (int64_t c : counts)
      if (c < 0) file.Fail(task_name, "negative Adam step count (corrupt data)");
    steps.task.emplace_back(static_cast<int>(g), std::move(counts));
  }
}

}  // namespace

void WriteCheckpointEntries(h5::File& file, std::span<const CheckpointEntry> entries) {
  for (const CheckpointEntry& e : entries) {
    if (e.params == nullptr) throw Error("checkpoint: entry '" + e.name + "' has no params");
    const nn::ParamSet& p = *e.params;
    for (const nn::TensorInfo& t : p.tensors()) {
      auto slab = [&](std::span<const float> s) { return s.subspan(t.offset, t.size); };
      const bool rows = e.stacked_over_learners && t.group != e.shared_group;
      auto write = [&](const std::string& name, std::span<const float> values) {
        file.Write<float>(name, slab(values), ToShape(t.shape));
        if (rows) MarkLearnerRows(file, name);
      };
      write(e.name + "/params/" + t.name, p.values());
      if (e.adam == nullptr) continue;
      write(e.name + "/adam/m/" + t.name, std::as_const(*e.adam).m());
      write(e.name + "/adam/v/" + t.name, std::as_const(*e.adam).v());
    }
    if (e.adam == nullptr) continue;
    for (size_t g = 0; g < p.groups().size(); ++g) {
      const int64_t step = e.adam->step(static_cast<int>(g));
      file.Write<int64_t>(e.name + "/adam/step/" + p.groups()[g].name,
                          std::span<const int64_t>(&step, 1), {1});
      const std::span<const int64_t> task_steps = e.adam->task_steps(static_cast<int>(g));
      if (!task_steps.empty()) {
        const std::string name = e.name + "/adam/task_steps/" + p.groups()[g].name;
        file.Write<int64_t>(name, task_steps, {task_steps.size()});
        if (e.stacked_over_learners) MarkLearnerRows(file, name);
      }
    }
  }
}

void ReadCheckpointEntries(const h5::File& file, std::span<const CheckpointEntry> entries,
                           const std::vector<std::string>& groups) {
  std::vector<Staged> staged;
  std::vector<StagedSteps> steps(entries.size());
  for (size_t i = 0; i < entries.size(); ++i) {
    if (entries[i].params == nullptr) throw Error("checkpoint: entry '" + entries[i].name + "' has no params");
    StageEntry(file, entries[i], groups, staged, steps[i]);
  }
  // everything read and checked: apply
  for (const Staged& s : staged) std::memcpy(s.dst, s.data.data(), s.data.size() * sizeof(float));
  for (size_t i = 0; i < entries.size(); ++i) {
    for (const auto& [g, step] : steps[i].group) entries[i].adam->set_step(g, step);
    for (const auto& [g, counts] : steps[i].task) entries[i].adam->set_task_steps(g, counts);
  }
}

void WriteCheckpointHeader(h5::File& file) {
  file.WriteAttribute("/", "format", std::string(kCheckpointFormat));
  file.WriteAttribute("/", "format_version", kCheckpointFormatVersion);
}

void SaveCheckpoint(const std::string& path, std::span<const CheckpointEntry> entries) {
  h5::CreateAtomically(path, [&](h5::File& file) {
    WriteCheckpointHeader(file);
    WriteCheckpointEntries(file, entries);
  });
}

void LoadCheckpoint(const std::string& path, std::span<const CheckpointEntry> entries,
                    const std::vector<std::string>& groups) {
  const h5::File file = h5::File::OpenReadOnly(path);
  if (!file.Exists("/") ) file.Fail("/", "unreadable root group");
  const std::string format = file.ReadStringAttribute("/", "format");
  if (format != kCheckpointFormat) file.Fail("/", "format '" + format + "' is not a checkpoint");
  const int64_t version = file.ReadIntAttribute("/", "format_version");
  if (version != kCheckpointFormatVersion) {
    file.Fail("/", "format_version " + std::to_string(version) + ", this build reads " +
                       std::to_string(kCheckpointFormatVersion));
  }
  ReadCheckpointEntries(file, entries, groups);
}

}  // namespace apb::storage
