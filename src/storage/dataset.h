// Transition datasets on disk in the D4RL layout (docs/datasets.md): flat datasets
// observations, next_observations (N x obs_dim), actions (N x act_dim) float32, rewards (N)
// float32, terminals, timeouts (N) bool, episode_starts (E) int64, and the run's identity as
// attributes on "/". Datasets are chunked and extendible, so a run appends as it goes.
//
// Crash safety: a writer works on `path + ".partial"` and renames it onto `path` only in
// Close(), after writing the final counts; appending to an existing file copies it to the
// partial name first. A crash therefore leaves either the old complete file or none under
// `path`, never a half-written one. Readers check every key, dtype, shape and length and name
// the file and key in every error.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "storage/hdf5.h"
#include "storage/hdf5_append.h"

namespace apb::storage {

inline constexpr const char* kDatasetFormat = "apb-dataset";
inline constexpr int64_t kDatasetFormatVersion = 1;
// Largest obs_dim/act_dim a reader accepts (MuJoCo tasks have tens to hundreds).
inline constexpr int64_t kMaxDatasetDim = 1 << 16;

// Attributes on "/".
struct DatasetInfo {
  std::string task_family;
  double task_param = 0.0;
  uint64_t seed = 0;
  std::string policy_source;  // checkpoint path (and learner), or "td3-training"
  int64_t horizon = 0;        // episode truncation length used while collecting
  std::string code_version = APB_VERSION;
  int64_t obs_dim = 0, act_dim = 0;
};

struct Dataset {
  DatasetInfo info;
  std::vector<float> observations;       // (N x obs_dim)
  std::vector<float> next_observations;  // (N x obs_dim)
  std::vector<float> actions;            // (N x act_dim)
  std::vector<float> rewards;            // (N)
  std::vector<uint8_t> terminals;        // (N) 0/1: the episode ended in a terminal state
  std::vector<uint8_t> timeouts;         // (N) 0/1: the episode was cut (time limit)
  std::vector<int64_t> episode_starts;   // (E) first row of each episode, increasing from 0
  std::string layout;  // DatasetOptions::Layout() of the file; "" if written before it was recorded
  int64_t size() const { return static_cast<int64_t>(rewards.size()); }
};

// Layout of the written datasets: 16384-row chunks, optional compression, optional Fletcher-32
// checksum per chunk (measured in docs/benchmarks.md). Named "<compression>[+fletcher32]" with
// compression one of none, gzip1..gzip9, shuffle-gzip1..shuffle-gzip9; the name is stored in the
// file attribute `layout` and checked against the datasets' filters on read.
struct DatasetOptions {
  h5::AppendOptions append;  // default: uncompressed, no checksum
  // Parses a layout name; throws naming `flag` for anything else.
  static DatasetOptions FromLayout(const std::string& layout,
                                   const std::string& flag = "--compression");
  std::string Layout() const;  // the name FromLayout parses
};

class DatasetWriter {
 public:
  // Starts a new dataset at `path` (written as path + ".partial" until Close).
  static std::unique_ptr<DatasetWriter> Create(const std::string& path, const DatasetInfo& info,
                                               const DatasetOptions& options = {});
  // Continues the complete dataset at `path`; `path` stays unchanged until Close.
  static std::unique_ptr<DatasetWriter> Append(const std::string& path);
  // Without Close the partial file is left behind and `path` is untouched (as after a crash).
  ~DatasetWriter();

  // Adds `rows` transitions; obs, next_obs: (rows x obs_dim), action: (rows x act_dim),
  // reward, terminal, timeout: (rows). Buffers a chunk's worth before writing. Throws naming
  // the key for a non-finite observation, action or reward.
  void Add(std::span<const float> obs, std::span<const float> action,
           std::span<const float> reward, std::span<const float> next_obs,
           std::span<const uint8_t> terminal, std::span<const uint8_t> timeout, int64_t rows);
  // Writes buffered rows and flushes the partial file. A failed write (here or in Add)
  // removes the partial file and leaves `path` as it was.
  void Flush();
  // Flush, final counts, sync to disk, rename onto the final path, sync the directory: Seal,
  // Commit and the directory sync. No Add afterwards. On a failure (a full disk) the partial
  // file is removed and `path` is left as it was.
  void Close();
  // The two halves of Close, for closing many files with overlapping disk writes
  // (rl::TransitionDumper): Seal writes the final counts and closes the partial file; Commit
  // syncs it and renames it onto `path` (the directory is the caller's to sync).
  void Seal();
  void Commit();
  const std::string& partial_path() const { return partial_; }

  int64_t size() const { return committed_ + buffered_; }
  const DatasetInfo& info() const { return info_; }
  const std::string& path() const { return path_; }

 private:
  DatasetWriter(std::string path, DatasetInfo info, h5::File file, int64_t chunk_rows);
  void OpenDatasets(bool create, const DatasetOptions& options);
  void WriteBuffered();  // AppendBuffered, abandoning the file if it fails
  void AppendBuffered();
  // After a failed write (a full disk): closes everything, ignoring errors, and removes the
  // partial file; the writer refuses further use.
  void Abandon() noexcept;
  std::array<h5::AppendableDataset*, 7> Datasets();

  std::string path_, partial_;
  DatasetInfo info_;
  h5::File file_;
  h5::AppendableDataset obs_ds_, next_obs_ds_, action_ds_, reward_ds_, terminal_ds_,
      timeout_ds_, starts_ds_;
  int64_t chunk_rows_, committed_ = 0, buffered_ = 0, episodes_ = 0;
  bool episode_open_ = false, closed_ = false, renamed_ = false;
  // rows not yet written, at most chunk_rows_ (capacity reserved once)
  std::vector<float> obs_, next_obs_;        // (chunk_rows x obs_dim)
  std::vector<float> action_;                // (chunk_rows x act_dim)
  std::vector<float> reward_;                // (chunk_rows)
  std::vector<uint8_t> terminal_, timeout_;  // (chunk_rows)
  std::vector<int64_t> starts_;              // (chunk_rows) episode starts not yet written
};

// Reads and validates a complete dataset; throws apb::Error naming the file and the key.
Dataset ReadDataset(const std::string& path);
// Reads only the attributes (after the same format checks).
DatasetInfo ReadDatasetInfo(const h5::File& file);

// Writes a whole in-memory dataset (Create + Add + Close).
void WriteDataset(const std::string& path, const Dataset& data,
                  const DatasetOptions& options = {});

}  // namespace apb::storage
