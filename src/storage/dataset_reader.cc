// ReadDataset: every key, dtype, shape and length checked against the attributes, every
// dataset's filters against the `layout` attribute, and the episode starts against the
// terminal/timeout flags; errors name the file and the key.
#include <vector>

#include "common/error.h"
#include "storage/dataset.h"

namespace apb::storage {
namespace {

using h5::DType;

// Reads `name` after checking its dtype and shape; out is resized to the element count.
template <class T>
void ReadChecked(const h5::File& f, const char* name, DType type, const h5::Shape& shape,
                 std::vector<T>* out) {
  const DType actual = h5::DatasetDType(f, name);
  if (actual != type)
    f.Fail(name, std::string("dtype ") + h5::DTypeName(actual) + ", expected " +
                     h5::DTypeName(type));
  const h5::Shape got = f.DatasetShape(name);
  if (got != shape)
    f.Fail(name, "shape " + h5::ShapeString(got) + ", expected " + h5::ShapeString(shape));
  hsize_t n = 1;
  for (hsize_t d : shape) n *= d;
  out->resize(n);
  h5::ReadRaw(f, name, type, out->data());
}

void CheckEpisodeStarts(const h5::File& f, const Dataset& d) {
  std::vector<int64_t> expected;
  const int64_t n = d.size();
  for (int64_t r = 0; r < n; ++r)
    if (r == 0 || d.terminals[r - 1] || d.timeouts[r - 1]) expected.push_back(r);
  if (d.episode_starts != expected)
    f.Fail("episode_starts", "does not match the terminals/timeouts flags (" +
                                 std::to_string(d.episode_starts.size()) + " starts, expected " +
                                 std::to_string(expected.size()) + ")");
  for (int64_t r = 0; r < n; ++r)
    if (d.terminals[r] && d.timeouts[r])
      f.Fail("terminals", "row " + std::to_string(r) + " is both terminal and timeout");
}

// The file's `layout` attribute, after checking that every dataset has exactly its filters;
// "" for a file written before the attribute existed (its filters are whatever HDF5 finds).
std::string CheckLayout(const h5::File& f) {
  if (H5Aexists_by_name(f.id(), "/", "layout", H5P_DEFAULT) <= 0) return "";
  const std::string layout = f.ReadStringAttribute("/", "layout");
  const DatasetOptions want =
      DatasetOptions::FromLayout(layout, "hdf5: " + f.path() + ": attribute 'layout'");
  for (const char* key : {"observations", "next_observations", "actions", "rewards", "terminals",
                          "timeouts", "episode_starts"}) {
    DatasetOptions got;
    got.append = h5::DatasetFilters(f, key);
    if (got.append.shuffle != want.append.shuffle ||
        got.append.deflate_level != want.append.deflate_level ||
        got.append.fletcher32 != want.append.fletcher32)
      f.Fail(key, "filters '" + got.Layout() + "' differ from attribute 'layout' = '" + layout +
                      "'");
  }
  return layout;
}

}  // namespace

DatasetInfo ReadDatasetInfo(const h5::File& f) {
  if (!f.Exists("/") || H5Aexists_by_name(f.id(), "/", "format", H5P_DEFAULT) <= 0)
    f.Fail("/", "attribute 'format' missing: not an apb dataset");
  if (f.ReadStringAttribute("/", "format") != kDatasetFormat)
    f.Fail("/", "attribute 'format' is not '" + std::string(kDatasetFormat) + "'");
  const int64_t version = f.ReadIntAttribute("/", "format_version");
  if (version != kDatasetFormatVersion)
    f.Fail("/", "format_version " + std::to_string(version) + ", this build reads " +
                    std::to_string(kDatasetFormatVersion));
  DatasetInfo info;
  info.task_family = f.ReadStringAttribute("/", "task_family");
  info.task_param = h5::ReadDoubleAttribute(f, "/", "task_param");
  info.seed = static_cast<uint64_t>(f.ReadIntAttribute("/", "seed"));
  info.policy_source = f.ReadStringAttribute("/", "policy_source");
  info.horizon = f.ReadIntAttribute("/", "horizon");
  info.code_version = f.ReadStringAttribute("/", "code_version");
  info.obs_dim = f.ReadIntAttribute("/", "obs_dim");
  info.act_dim = f.ReadIntAttribute("/", "act_dim");
  if (info.obs_dim <= 0 || info.act_dim <= 0) f.Fail("/", "obs_dim/act_dim must be positive");
  return info;
}

Dataset ReadDataset(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  Dataset d;
  d.info = ReadDatasetInfo(f);
  if (f.ReadIntAttribute("/", "complete") != 1)
    f.Fail("/", "incomplete: the writer did not close it (crashed or still running)");
  const int64_t n_attr = f.ReadIntAttribute("/", "num_transitions");
  const int64_t e_attr = f.ReadIntAttribute("/", "num_episodes");
  if (n_attr < 0 || e_attr < 0) f.Fail("/", "negative num_transitions/num_episodes");
  const hsize_t n = static_cast<hsize_t>(n_attr), e = static_cast<hsize_t>(e_attr);
  const hsize_t ds = d.info.obs_dim, da = d.info.act_dim;
  ReadChecked(f, "observations", DType::kFloat32, {n, ds}, &d.observations);
  ReadChecked(f, "next_observations", DType::kFloat32, {n, ds}, &d.next_observations);
  ReadChecked(f, "actions", DType::kFloat32, {n, da}, &d.actions);
  ReadChecked(f, "rewards", DType::kFloat32, {n}, &d.rewards);
  ReadChecked(f, "terminals", DType::kBool, {n}, &d.terminals);
  ReadChecked(f, "timeouts", DType::kBool, {n}, &d.timeouts);
  ReadChecked(f, "episode_starts", DType::kInt64, {e}, &d.episode_starts);
  CheckEpisodeStarts(f, d);
  d.layout = CheckLayout(f);
  return d;
}

}  // namespace apb::storage
