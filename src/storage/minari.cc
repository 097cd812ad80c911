#include "storage/minari.h"

#include <sys/stat.h>

#include <filesystem>
#include <regex>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/file_checks.h"
#include "storage/finite.h"
#include "storage/hdf5_append.h"
#include "storage/hdf5_atomic.h"

namespace apb::storage {
namespace {

namespace fs = std::filesystem;

// minari_version values: Minari 0.4 requires its installed version to satisfy the HDF5
// attribute as a specifier; Minari 0.5 requires metadata.json's value to be one of the
// dataset versions it supports (0.4.0 .. 0.5.x).
constexpr const char* kMinari04Specifier = "~=0.4.0";
constexpr const char* kMinari05Version = "0.5.0";

std::string JsonString(const std::string& s) {
  std::ostringstream j;
  j << '"';
  for (const unsigned char c : s) {
    if (c == '"' || c == '\\') {
      j << '\\' << c;
    } else if (c < 0x20) {
      static const char* kHex = "0123456789abcdef";
      j << "\\u00" << kHex[c >> 4] << kHex[c & 15];
    } else {
      j << c;
    }
  }
  return j.str() + '"';
}

// A gymnasium Box as Minari's serialize_space writes it (a JSON object in a string); Python's
// json reads the Infinity of an unbounded Box.
std::string BoxSpace(int64_t dim, const char* low, const char* high) {
  std::string lows, highs;
  for (int64_t i = 0; i < dim; ++i) {
    lows += std::string(i ? ", " : "") + low;
    highs += std::string(i ? ", " : "") + high;
  }
  return "{\"type\": \"Box\", \"dtype\": \"float32\", \"shape\": [" + std::to_string(dim) +
         "], \"low\": [" + lows + "], \"high\": [" + highs + "]}";
}
std::string ObservationSpace(const Dataset& d) { return BoxSpace(d.info.obs_dim, "-Infinity", "Infinity"); }
std::string ActionSpace(const Dataset& d) { return BoxSpace(d.info.act_dim, "-1.0", "1.0"); }

// data/metadata.json, the metadata Minari 0.5 reads (0.4 reads the HDF5 attributes).
std::string MetadataJson(const Dataset& d, const std::string& id, int64_t episodes) {
  std::ostringstream j;
  j.precision(17);
  j << "{\n  \"dataset_id\": " << JsonString(id) << ",\n  \"total_episodes\": " << episodes
    << ",\n  \"total_steps\": " << d.size() << ",\n  \"data_format\": \"hdf5\""
    << ",\n  \"minari_version\": \"" << kMinari05Version << "\",\n  \"observation_space\": "
    << JsonString(ObservationSpace(d)) << ",\n  \"action_space\": "
    << JsonString(ActionSpace(d)) << ",\n  \"algorithm_name\": "
    << JsonString(d.info.policy_source) << ",\n  \"env_name\": "
    << JsonString("apb/" + d.info.task_family) << ",\n  \"task_param\": " << d.info.task_param
    << ",\n  \"seed\": " << d.info.seed << ",\n  \"horizon\": " << d.info.horizon
    << ",\n  \"code_version\": " << JsonString(d.info.code_version) << "\n}\n";
  return j.str();
}

// One episode of rows [begin, end) as group episode_<index>.
void WriteEpisode(const Dataset& d, int64_t index, int64_t begin, int64_t end, h5::File& f) {
  const std::string g = "episode_" + std::to_string(index);
  h5::Id group(H5Gcreate2(f.id(), g.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  if (!group.valid() || !group.Close()) f.Fail(g, "cannot create group");
  const int64_t t = end - begin, ds = d.info.obs_dim, da = d.info.act_dim;
  h5::AppendOptions o;
  o.chunk_rows = std::max<int64_t>(1, t + 1);
  o.fletcher32 = true;  // a one-off export: h5py verifies it for Minari's users
  using h5::DType;
  std::vector<uint8_t> trunc(d.timeouts.begin() + begin, d.timeouts.begin() + end);  // (T)
  // an episode cut by the end of the dataset counts as truncated
  if (!d.terminals[end - 1]) trunc.back() = 1;
  struct Part {
    const char* key;
    DType type;
    int64_t cols;
    const void* rows;
  } parts[] = {{"observations", DType::kFloat32, ds, d.observations.data() + begin * ds},
               {"actions", DType::kFloat32, da, d.actions.data() + begin * da},
               {"rewards", DType::kFloat32, 0, d.rewards.data() + begin},
               {"terminations", DType::kBool, 0, d.terminals.data() + begin},
               {"truncations", DType::kBool, 0, trunc.data()}};
  for (const Part& p : parts) {
    auto ds_out = h5::AppendableDataset::Create(f, g + "/" + p.key, p.type, p.cols, o);
    ds_out.Append(p.rows, t);
    if (&p == &parts[0])  // T+1 observations: the last is the final next observation
      ds_out.Append(d.next_observations.data() + (end - 1) * ds, 1);
    ds_out.WriteChecksum();
    ds_out.Close();
  }
  f.WriteAttribute(g, "id", index);
  f.WriteAttribute(g, "total_steps", t);
}

void WriteMainData(const Dataset& d, const std::string& id, const std::string& path) {
  const int64_t episodes = static_cast<int64_t>(d.episode_starts.size());
  h5::CreateAtomically(path, [&](h5::File& f) {
    for (int64_t e = 0; e < episodes; ++e) {
      const int64_t end = e + 1 < episodes ? d.episode_starts[e + 1] : d.size();
      WriteEpisode(d, e, d.episode_starts[e], end, f);
    }
    // what Minari 0.4 reads from the file: str (variable-length) texts, integer counts
    h5::WriteTextAttribute(f, "/", "dataset_id", id);
    h5::WriteTextAttribute(f, "/", "minari_version", kMinari04Specifier);
    h5::WriteTextAttribute(f, "/", "observation_space", ObservationSpace(d));
    h5::WriteTextAttribute(f, "/", "action_space", ActionSpace(d));
    f.WriteAttribute("/", "total_episodes", episodes);
    f.WriteAttribute("/", "total_steps", d.size());
    h5::WriteTextAttribute(f, "/", "env_name", "apb/" + d.info.task_family);
    h5::WriteTextAttribute(f, "/", "algorithm_name", d.info.policy_source);
    h5::WriteTextAttribute(f, "/", "code_version", d.info.code_version);
    h5::WriteDoubleAttribute(f, "/", "task_param", d.info.task_param);
  });
}

void CheckExportable(const Dataset& d, const std::string& id) {
  if (d.episode_starts.empty()) throw Error("minari: the dataset has no episodes");
  for (const std::vector<float>* v :
       {&d.observations, &d.next_observations, &d.actions, &d.rewards})
    if (!AllFinite(*v)) throw Error("minari: the dataset holds non-finite values");
  // both loaders' dataset-id rules: Minari 0.4 (env-dataset-vN, no namespace) and 0.5
  // ((namespace/)name-vN, name of word characters and '-')
  static const std::regex kId("[A-Za-z0-9_]+-[A-Za-z0-9_-]+-v[0-9]+");
  if (!std::regex_match(id, kId))
    throw Error("minari: --dataset-id '" + id +
                "' is not of the form ENV-NAME-vN (letters, digits, '_' and '-'; no '/'), "
                "which both Minari 0.4 and 0.5 accept");
}

// Refuses a `data` that is a symbolic link or not a directory.
void RequireDirectoryOrNothing(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) return;
  if (!S_ISDIR(st.st_mode))
    throw Error("minari: " + path + " is " + FileKindName(st.st_mode) + ", not a directory");
}

}  // namespace

std::string DefaultMinariId(const std::string& family) { return "apb-" + family + "-v0"; }

void ExportMinari(const Dataset& d, const std::string& dataset_id, const std::string& dir) {
  CheckExportable(d, dataset_id);
  const std::string data = dir + "/data", partial = data + ".partial", old = data + ".old";
  for (const std::string& p : {dir, data, partial, old}) RequireDirectoryOrNothing(p);
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial, ec);
  if (ec) throw Error("minari: cannot create " + partial + ": " + ec.message());
  try {
    WriteMainData(d, dataset_id, partial + "/main_data.hdf5");
    WriteAtomically(partial + "/metadata.json", [&](const std::string& tmp) {
      WriteFileBytes(tmp, MetadataJson(d, dataset_id,
                                       static_cast<int64_t>(d.episode_starts.size())));
    });
  } catch (...) {
    fs::remove_all(partial, ec);
    throw;
  }
  // DIR/data is the old export, absent, or the new one; never a mix of the two
  fs::remove_all(old, ec);
  if (fs::exists(data)) fs::rename(data, old, ec);
  if (!ec) fs::rename(partial, data, ec);
  if (ec) throw Error("minari: cannot move " + partial + " to " + data + ": " + ec.message());
  SyncParentDirectory(data);
  fs::remove_all(old, ec);
}

}  // namespace apb::storage
