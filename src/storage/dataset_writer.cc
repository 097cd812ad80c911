// DatasetWriter: buffered appends to the extendible datasets of a partial file, renamed into
// place on Close (see dataset.h for the crash-safety argument).
#include <algorithm>
#include <filesystem>
#include <tuple>

#include "common/error.h"
#include "common/file_checks.h"
#include "storage/crc32c.h"
#include "storage/dataset.h"
#include "storage/finite.h"

namespace apb::storage {
namespace {

void WriteInfo(const DatasetInfo& info, h5::File& f) {
  f.WriteAttribute("/", "format", kDatasetFormat);
  f.WriteAttribute("/", "format_version", kDatasetFormatVersion);
  f.WriteAttribute("/", "task_family", info.task_family);
  h5::WriteDoubleAttribute(f, "/", "task_param", info.task_param);
  f.WriteAttribute("/", "seed", static_cast<int64_t>(info.seed));
  f.WriteAttribute("/", "policy_source", info.policy_source);
  f.WriteAttribute("/", "horizon", info.horizon);
  f.WriteAttribute("/", "code_version", info.code_version);
  f.WriteAttribute("/", "obs_dim", info.obs_dim);
  f.WriteAttribute("/", "act_dim", info.act_dim);
}

// The first row of (rows x cols) `v` with a non-finite value, or -1.
int64_t FirstNonFiniteRow(std::span<const float> v, int64_t cols) {
  const int64_t i = FirstNonFinite(v);
  return i < 0 ? -1 : i / cols;
}

// Refuses a special file or symbolic link under the final or the partial name; removes a
// stale partial file.
void PrepareTarget(const std::string& path, const std::string& partial) {
  RequireReplaceable(path, "dataset");
  if (RequireReplaceable(partial, "dataset")) std::filesystem::remove(partial);
}

}  // namespace

DatasetOptions DatasetOptions::FromLayout(const std::string& layout, const std::string& flag) {
  DatasetOptions o;
  std::string rest = layout;
  const std::string checksum = "+fletcher32";
  if (rest.size() > checksum.size() && rest.ends_with(checksum)) {
    o.append.fletcher32 = true;
    rest.resize(rest.size() - checksum.size());
  }
  if (rest == "none") return o;
  if (rest.starts_with("shuffle-")) {
    o.append.shuffle = true;
    rest = rest.substr(8);
  }
  if (rest.size() == 5 && rest.starts_with("gzip") && rest[4] >= '1' && rest[4] <= '9') {
    o.append.deflate_level = rest[4] - '0';
    return o;
  }
  throw Error(flag + ": unknown layout '" + layout +
              "' (none, gzip1..gzip9 or shuffle-gzip1..shuffle-gzip9, each optionally "
              "followed by +fletcher32)");
}

std::string DatasetOptions::Layout() const {
  std::string name = append.deflate_level == 0
                         ? "none"
                         : std::string(append.shuffle ? "shuffle-" : "") + "gzip" +
                               std::to_string(append.deflate_level);
  return append.fletcher32 ? name + "+fletcher32" : name;
}

DatasetWriter::DatasetWriter(std::string path, DatasetInfo info, h5::File file,
                             int64_t chunk_rows)
    : path_(std::move(path)),
      partial_(path_ + ".partial"),
      info_(std::move(info)),
      file_(std::move(file)),
      chunk_rows_(chunk_rows) {
  // reserved, not sized: a short run (thirty --dump files of a few thousand rows) touches only
  // the memory it fills, not a whole chunk per file
  obs_.reserve(chunk_rows * info_.obs_dim);
  next_obs_.reserve(chunk_rows * info_.obs_dim);
  action_.reserve(chunk_rows * info_.act_dim);
  reward_.reserve(chunk_rows);
  terminal_.reserve(chunk_rows);
  timeout_.reserve(chunk_rows);
  starts_.reserve(chunk_rows);
}

DatasetWriter::~DatasetWriter() = default;

void DatasetWriter::OpenDatasets(bool create, const DatasetOptions& options) {
  using h5::DType;
  auto open = [&](const char* name, DType t, int64_t cols) {
    return create ? h5::AppendableDataset::Create(file_, name, t, cols, options.append)
                  : h5::AppendableDataset::Open(file_, name, t, cols);
  };
  obs_ds_ = open("observations", DType::kFloat32, info_.obs_dim);
  next_obs_ds_ = open("next_observations", DType::kFloat32, info_.obs_dim);
  action_ds_ = open("actions", DType::kFloat32, info_.act_dim);
  reward_ds_ = open("rewards", DType::kFloat32, 0);
  terminal_ds_ = open("terminals", DType::kBool, 0);
  timeout_ds_ = open("timeouts", DType::kBool, 0);
  starts_ds_ = open("episode_starts", DType::kInt64, 0);
}

std::unique_ptr<DatasetWriter> DatasetWriter::Create(const std::string& path,
                                                     const DatasetInfo& info,
                                                     const DatasetOptions& options) {
  if (info.obs_dim <= 0 || info.act_dim <= 0)
    throw Error("dataset: " + path + ": obs_dim and act_dim must be positive");
  if (options.append.chunk_rows < 1)
    throw Error("dataset: " + path + ": chunk_rows must be >= 1");
  if (options.append.shuffle && options.append.deflate_level == 0)
    throw Error("dataset: " + path + ": shuffle without gzip is not a layout");
  PrepareTarget(path, path + ".partial");
  h5::File f = h5::File::Create(path + ".partial");
  WriteInfo(info, f);
  f.WriteAttribute("/", "layout", options.Layout());
  f.WriteAttribute("/", "num_transitions", int64_t{0});
  f.WriteAttribute("/", "num_episodes", int64_t{0});
  f.WriteAttribute("/", "complete", int64_t{0});
  std::unique_ptr<DatasetWriter> w(
      new DatasetWriter(path, info, std::move(f), options.append.chunk_rows));
  w->OpenDatasets(true, options);
  return w;
}

std::unique_ptr<DatasetWriter> DatasetWriter::Append(const std::string& path) {
  const Dataset old = ReadDataset(path);  // validates everything before we touch it
  const std::string partial = path + ".partial";
  PrepareTarget(path, partial);
  std::error_code ec;
  std::filesystem::copy_file(path, partial, std::filesystem::copy_options::overwrite_existing,
                             ec);
  if (ec) throw Error("dataset: cannot copy " + path + " to " + partial + ": " + ec.message());
  h5::File f = h5::File::OpenReadWrite(partial);
  h5::SetIntAttribute(f, "/", "complete", 0);
  // buffer whole chunks of the file's own chunking
  const int64_t chunk_rows =
      std::max<int64_t>(1, h5::DatasetFilters(f, "observations").chunk_rows);
  std::unique_ptr<DatasetWriter> w(new DatasetWriter(path, old.info, std::move(f), chunk_rows));
  w->OpenDatasets(false, {});
  // the CRCs continue from the old rows (verified by ReadDataset, or computed here for a file
  // of an earlier apb that stored none)
  auto crc = [](const auto& v) { return Crc32c(0, v.data(), v.size() * sizeof(v[0])); };
  w->obs_ds_.set_crc(crc(old.observations));
  w->next_obs_ds_.set_crc(crc(old.next_observations));
  w->action_ds_.set_crc(crc(old.actions));
  w->reward_ds_.set_crc(crc(old.rewards));
  w->terminal_ds_.set_crc(crc(old.terminals));
  w->timeout_ds_.set_crc(crc(old.timeouts));
  w->starts_ds_.set_crc(crc(old.episode_starts));
  w->committed_ = old.size();
  w->episodes_ = static_cast<int64_t>(old.episode_starts.size());
  w->episode_open_ = old.size() > 0 && !old.terminals.back() && !old.timeouts.back();
  return w;
}

void DatasetWriter::Add(std::span<const float> obs, std::span<const float> action,
                        std::span<const float> reward, std::span<const float> next_obs,
                        std::span<const uint8_t> terminal, std::span<const uint8_t> timeout,
                        int64_t rows) {
  const int64_t ds = info_.obs_dim, da = info_.act_dim;
  if (closed_) throw Error("dataset: " + path_ + ": Add after Close or a failed write");
  if (static_cast<int64_t>(obs.size()) != rows * ds ||
      static_cast<int64_t>(next_obs.size()) != rows * ds ||
      static_cast<int64_t>(action.size()) != rows * da ||
      static_cast<int64_t>(reward.size()) != rows ||
      static_cast<int64_t>(terminal.size()) != rows ||
      static_cast<int64_t>(timeout.size()) != rows)
    throw Error("dataset: " + path_ + ": Add with buffers that do not match " +
                std::to_string(rows) + " rows");
  for (const auto& [name, v, cols] : {std::tuple{"observations", obs, ds},
                                      std::tuple{"next_observations", next_obs, ds},
                                      std::tuple{"actions", action, da},
                                      std::tuple{"rewards", reward, int64_t{1}}})
    if (const int64_t r = FirstNonFiniteRow(v, cols); r >= 0)
      throw Error("dataset: " + path_ + ": '" + name + "' of added row " + std::to_string(r) +
                  " is not finite");
  for (int64_t done = 0; done < rows;) {
    const int64_t n = std::min(rows - done, chunk_rows_ - buffered_);
    obs_.insert(obs_.end(), obs.data() + done * ds, obs.data() + (done + n) * ds);
    next_obs_.insert(next_obs_.end(), next_obs.data() + done * ds,
                     next_obs.data() + (done + n) * ds);
    action_.insert(action_.end(), action.data() + done * da, action.data() + (done + n) * da);
    reward_.insert(reward_.end(), reward.data() + done, reward.data() + done + n);
    for (int64_t r = done; r < done + n; ++r) {
      terminal_.push_back(terminal[r] != 0);
      timeout_.push_back(timeout[r] != 0);
      if (!episode_open_) {
        starts_.push_back(committed_ + buffered_ + r - done);
        ++episodes_;
      }
      episode_open_ = !terminal_.back() && !timeout_.back();
    }
    buffered_ += n;
    done += n;
    if (buffered_ == chunk_rows_) WriteBuffered();
  }
}

// Capacities stay reserved (clear keeps them), so Add never allocates.
void DatasetWriter::WriteBuffered() {
  try {
    AppendBuffered();
  } catch (...) {
    Abandon();
    throw;
  }
}

void DatasetWriter::AppendBuffered() {
  obs_ds_.Append(obs_.data(), buffered_);
  next_obs_ds_.Append(next_obs_.data(), buffered_);
  action_ds_.Append(action_.data(), buffered_);
  reward_ds_.Append(reward_.data(), buffered_);
  terminal_ds_.Append(terminal_.data(), buffered_);
  timeout_ds_.Append(timeout_.data(), buffered_);
  starts_ds_.Append(starts_.data(), static_cast<int64_t>(starts_.size()));
  for (auto* v : {&obs_, &next_obs_, &action_, &reward_}) v->clear();
  for (auto* v : {&terminal_, &timeout_}) v->clear();
  starts_.clear();
  committed_ += buffered_;
  buffered_ = 0;
}

void DatasetWriter::Flush() {
  if (closed_) throw Error("dataset: " + path_ + ": Flush after Close or a failed write");
  WriteBuffered();
  try {
    h5::SetIntAttribute(file_, "/", "num_transitions", committed_);
    h5::SetIntAttribute(file_, "/", "num_episodes", episodes_);
    for (h5::AppendableDataset* d : Datasets()) d->WriteChecksum();
    if (!file_.checksummed()) h5::SetStringAttribute(file_, "/", "integrity", "crc32c");
    h5::Flush(file_);
  } catch (...) {
    Abandon();
    throw;
  }
}

void DatasetWriter::Abandon() noexcept {
  closed_ = true;
  for (h5::AppendableDataset* d : Datasets()) *d = h5::AppendableDataset();
  file_.Abandon();
  std::error_code ignored;
  std::filesystem::remove(partial_, ignored);  // frees the space; `path` keeps its content
}

std::array<h5::AppendableDataset*, 7> DatasetWriter::Datasets() {
  return {&obs_ds_, &next_obs_ds_, &action_ds_, &reward_ds_, &terminal_ds_, &timeout_ds_,
          &starts_ds_};
}

void DatasetWriter::Close() {
  Seal();
  Commit();
  SyncParentDirectory(path_);
}

void DatasetWriter::Seal() {
  if (closed_) return;
  Flush();
  closed_ = true;
  try {
    h5::SetIntAttribute(file_, "/", "complete", 1);
    for (h5::AppendableDataset* d : Datasets()) d->Close();
    file_.Close();  // flushed and closed, each step checked
  } catch (...) {
    Abandon();  // a full disk
    throw;
  }
}

void DatasetWriter::Commit() {
  if (renamed_) return;
  try {
    SyncFile(partial_);  // on disk before it takes the final name
  } catch (...) {
    Abandon();
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(partial_, path_, ec);
  if (ec) throw Error("dataset: cannot rename " + partial_ + " to " + path_ + ": " + ec.message());
  renamed_ = true;
}

void WriteDataset(const std::string& path, const Dataset& d, const DatasetOptions& options) {
  auto w = DatasetWriter::Create(path, d.info, options);
  w->Add(d.observations, d.actions, d.rewards, d.next_observations, d.terminals, d.timeouts,
         d.size());
  w->Close();
}

}  // namespace apb::storage
