// ReadDataset: every key, dtype, shape and length checked against the attributes (before
// anything is allocated), every dataset's values against its CRC and its filters against the
// `layout` attribute, real values for finiteness, and the episode starts against the
// terminal/timeout flags; errors name the file and the key.
#include <cmath>
#include <vector>

#include "common/error.h"
#include "storage/dataset.h"
#include "storage/finite.h"

namespace apb::storage {
namespace {

using h5::DType;

// Observations, actions and rewards are real numbers; NaN or Inf in them is damage.
void RequireFinite(const h5::File& f, const char* name, const std::vector<float>& v,
                   int64_t cols) {
  if (const int64_t i = FirstNonFinite(v); i >= 0)
    f.Fail(name, "row " + std::to_string(i / cols) + " holds " + std::to_string(v[i]) +
                     " (not finite)");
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
  if (info.obs_dim <= 0 || info.act_dim <= 0 || info.obs_dim > kMaxDatasetDim ||
      info.act_dim > kMaxDatasetDim)
    f.Fail("/", "obs_dim/act_dim must be in 1.." + std::to_string(kMaxDatasetDim));
  if (!std::isfinite(info.task_param)) f.Fail("/", "task_param is not finite");
  if (info.horizon < 0) f.Fail("/", "negative horizon");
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
  h5::ReadTyped(f, "observations", DType::kFloat32, {n, ds}, &d.observations);
  h5::ReadTyped(f, "next_observations", DType::kFloat32, {n, ds}, &d.next_observations);
  h5::ReadTyped(f, "actions", DType::kFloat32, {n, da}, &d.actions);
  h5::ReadTyped(f, "rewards", DType::kFloat32, {n}, &d.rewards);
  h5::ReadTyped(f, "terminals", DType::kBool, {n}, &d.terminals);
  h5::ReadTyped(f, "timeouts", DType::kBool, {n}, &d.timeouts);
  h5::ReadTyped(f, "episode_starts", DType::kInt64, {e}, &d.episode_starts);
  RequireFinite(f, "observations", d.observations, d.info.obs_dim);
  RequireFinite(f, "next_observations", d.next_observations, d.info.obs_dim);
  RequireFinite(f, "actions", d.actions, d.info.act_dim);
  RequireFinite(f, "rewards", d.rewards, 1);
  CheckEpisodeStarts(f, d);
  d.layout = CheckLayout(f);
  return d;
}

}  // namespace apb::storage
