// Whole vectors in and out of a checkpoint file: the pieces each component's Save and Load
// write their state with (dataset shape checked on read); and the parts every loop's
// checkpoint shares: its header attributes, its evaluation curve, and the one-process write.
#pragma once

#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "common/error.h"
#include "rl/training_run.h"
#include "storage/hdf5.h"
#include "storage/hdf5_atomic.h"
#include "storage/learner_blocks.h"

namespace apb::rl {

// Writes `v` as dataset `name`, a vector unless `shape` is given.
template <class T>
void WriteVector(h5::File& f, const std::string& name, const std::vector<T>& v,
                 h5::Shape shape = {}) {
  if (shape.empty()) shape = {v.size()};
  f.Write<T>(name, std::span<const T>(v), shape);
}

// WriteVector of state with one row (or block of rows) per learner, marked so for checkpoints
// split over MPI ranks (storage/learner_blocks.h).
template <class T>
void WriteLearnerRows(h5::File& f, const std::string& name, const std::vector<T>& v,
                      h5::Shape shape = {}) {
  WriteVector(f, name, v, std::move(shape));
  storage::MarkLearnerRows(f, name);
}

// Reads dataset `name`, which must have exactly `shape`.
template <class T>
std::vector<T> ReadVector(const h5::File& f, const std::string& name, const h5::Shape& shape) {
  size_t count = 1;
  for (hsize_t d : shape) count *= d;
  std::vector<T> v(count);
  f.Read<T>(name, shape, std::span<T>(v));
  return v;
}

// Rows of one width (one per evaluation: its episode returns) as one (rows x width) dataset.
inline void WriteRows(h5::File& f, const std::string& name,
                      const std::vector<std::vector<double>>& rows, size_t width) {
  std::vector<double> flat;
  for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
  WriteVector(f, name, flat, {rows.size(), width});
}

inline std::vector<std::vector<double>> ReadRows(const h5::File& f, const std::string& name,
                                                 size_t count, size_t width) {
  const std::vector<double> flat = ReadVector<double>(f, name, {count, width});
  std::vector<std::vector<double>> rows;
  for (size_t i = 0; i < count; ++i)
    rows.emplace_back(flat.begin() + i * width, flat.begin() + (i + 1) * width);
  return rows;
}

// The root attributes of a loop's checkpoint: format, format_version, run, identity, code_version.
inline void WriteRunHeader(h5::File& f, const std::string& format, int64_t format_version,
                           const RunDescription& run) {
  f.WriteAttribute("/", "format", format);
  f.WriteAttribute("/", "format_version", format_version);
  f.WriteAttribute("/", "run", run.description);
  f.WriteAttribute("/", "identity", run.identity);
  f.WriteAttribute("/", "code_version", std::string(APB_VERSION));
}

// Writes a one-process loop's checkpoint: its header, then what write_state writes,
// atomically (a failed write keeps the old file).
inline void SaveRunCheckpoint(const std::string& path, const std::string& format,
                              int64_t format_version, const RunDescription& run,
                              const std::function<void(h5::File&)>& write_state) {
  h5::CreateAtomically(path, [&](h5::File& f) {
    WriteRunHeader(f, format, format_version, run);
    write_state(f);
  });
}

// Opens `path`, a loop's checkpoint, after checking its header: apb::Error if the file is
// missing, of another format (the message then says `not_this`, e.g. "not an offline run
// checkpoint"), of another format version, or written by another run configuration.
inline h5::File OpenRunCheckpoint(const std::string& path, const std::string& format,
                                  int64_t format_version, const RunDescription& run,
                                  const std::string& not_this) {
  if (!std::filesystem::exists(path)) throw Error("checkpoint: " + path + " not found");
  h5::File f = h5::File::OpenReadOnly(path);
  if (f.ReadStringAttribute("/", "format") != format) f.Fail("/", not_this);
  if (f.ReadIntAttribute("/", "format_version") != format_version)
    f.Fail("/", "format_version differs from this build's " + std::to_string(format_version));
  if (f.ReadStringAttribute("/", "identity") != run.identity)
    f.Fail("/", "written by a different run configuration");
  return f;
}

// An offline loop's update count and the loss of every update: loop/updates (1), loop/losses.
inline void WriteUpdates(h5::File& f, int64_t updates, const std::vector<double>& losses) {
  WriteVector(f, "loop/updates", std::vector<int64_t>{updates});
  WriteVector(f, "loop/losses", losses);
}

// Their inverse, the count in [0, budget].
inline int64_t ReadUpdates(const h5::File& f, int64_t budget, std::vector<double>* losses) {
  const int64_t updates = ReadVector<int64_t>(f, "loop/updates", {1})[0];
  if (updates < 0) f.Fail("loop/updates", "negative (corrupt data)");
  if (updates > budget) {
    f.Fail("loop/updates", "the checkpoint is at update " + std::to_string(updates) +
                               ", past this run's budget of " + std::to_string(budget));
  }
  *losses = ReadVector<double>(f, "loop/losses", {static_cast<hsize_t>(updates)});
  return updates;
}

// An evaluation curve as GROUP/curve_steps (m) and GROUP/curve_returns (m x learners).
inline void WriteCurve(h5::File& f, const std::string& group, const std::vector<EvalPoint>& curve,
                       hsize_t learners) {
  std::vector<int64_t> steps;
  std::vector<double> returns;
  for (const EvalPoint& p : curve) {
    steps.push_back(p.step);
    returns.insert(returns.end(), p.returns.begin(), p.returns.end());
  }
  WriteVector(f, group + "/curve_steps", steps);
  WriteVector(f, group + "/curve_returns", returns, {curve.size(), learners});
}

inline std::vector<EvalPoint> ReadCurve(const h5::File& f, const std::string& group,
                                        hsize_t learners) {
  const std::string steps_name = group + "/curve_steps";
  const h5::Shape shape = f.DatasetShape(steps_name);
  if (shape.size() != 1) f.Fail(steps_name, "not a vector");
  const hsize_t m = shape[0];
  const auto steps = ReadVector<int64_t>(f, steps_name, {m});
  const auto returns = ReadVector<double>(f, group + "/curve_returns", {m, learners});
  std::vector<EvalPoint> curve(m);
  for (hsize_t i = 0; i < m; ++i) {
    curve[i].step = steps[i];
    curve[i].returns.assign(returns.begin() + i * learners, returns.begin() + (i + 1) * learners);
  }
  return curve;
}

}  // namespace apb::rl
