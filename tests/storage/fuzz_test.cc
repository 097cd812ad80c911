// Bounded fuzzing of every file kind apb reads: a few hundred mutants each of a parameter
// checkpoint, a policy file, a dataset, a state sample and a curve (bits flipped, bytes
// overwritten, ranges zeroed, the file truncated), each read in a child process with a
// timeout. A mutant must read back identically or fail with an apb::Error: never a signal,
// a hang, another exception or silently changed values. Datasets in h5py's default format
// (no metadata checksums or CRCs: what earlier apb versions wrote) may read back changed --
// nothing in them can tell -- but must not crash or hang either (libhdf5 1.10.8 itself
// crashes on some of them; apb probes those in a child process, see hdf5.h).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/rng.h"
#include "nn/apb_policy.h"
#include "rl/policy_file.h"
#include "storage/curve_file.h"
#include "storage/param_checkpoint.h"
#include "storage/state_sample.h"
#include "storage/storage_test_util.h"

namespace apb::storage {
namespace {

constexpr int kMutants = 300;  // per file kind
constexpr unsigned kChildSeconds = 20;

// How a reader treated one mutant; the child's exit status.
// kProbedCrash: an apb::Error saying libhdf5 crashed decoding the file in apb's probe child.
enum Outcome { kIdentical = 0, kCleanError = 1, kChanged = 2, kOtherException = 3, kProbedCrash = 4 };

std::vector<char> Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void Spit(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), bytes.size());
}

// What to mutate and what to accept.
struct FuzzOptions {
  int mutants = kMutants;
  bool changes_allowed = false;  // files without checksums cannot tell
  size_t begin = 0, end = SIZE_MAX;  // mutations start in [begin, end)
};

// One random mutation of `bytes` starting in [o.begin, o.end); returns its description.
std::string Mutate(Rng& rng, const FuzzOptions& o, std::vector<char>& bytes) {
  const size_t n = bytes.size(), lo = std::min(o.begin, n - 1), hi = std::min(o.end, n);
  const size_t at = lo + rng.Below(hi - lo);
  switch (rng.Below(4)) {
    case 0:
      bytes[at] ^= static_cast<char>(1 << rng.Below(8));
      return "bit flip at " + std::to_string(at);
    case 1: {
      const size_t len = std::min<size_t>(1 + rng.Below(8), n - at);
      for (size_t i = 0; i < len; ++i) bytes[at + i] = static_cast<char>(rng.Below(256));
      return std::to_string(len) + " random bytes at " + std::to_string(at);
    }
    case 2: {
      const size_t len = std::min<size_t>(64, n - at);
      std::fill(bytes.begin() + at, bytes.begin() + at + len, 0);
      return std::to_string(len) + " zero bytes at " + std::to_string(at);
    }
    default:
      bytes.resize(at);
      return "truncated to " + std::to_string(at) + " bytes";
  }
}

// Outcome of `read` (true: the file read back identically).
int Classify(const std::function<bool()>& read) {
  try {
    return read() ? kIdentical : kChanged;
  } catch (const Error& e) {
    return std::string(e.what()).find("libhdf5 crashes") != std::string::npos ? kProbedCrash
                                                                              : kCleanError;
  } catch (...) {
    return kOtherException;
  }
}

// Reads mutants [first, last) of `original` (written to `path`) in one child process, one outcome
// byte per mutant through a pipe (a fork per mutant costs more than the read on this VM).
// Returns the outcomes received and, if the child died, -signal for the mutant it died on.
std::vector<int> ReadMutantsInChild(const std::vector<char>& original, const std::string& path,
                                    uint64_t seed, int first, const FuzzOptions& o,
                                    const std::function<bool()>& read) {
  int fds[2];
  if (::pipe(fds) != 0) return {-1};
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    for (int i = first; i < o.mutants; ++i) {
      Rng rng(seed, static_cast<uint64_t>(i));
      std::vector<char> bytes = original;
      Mutate(rng, o, bytes);
      Spit(path, bytes);
      ::alarm(kChildSeconds);  // per mutant: a hang ends the child with SIGALRM
      const char code = static_cast<char>(Classify(read));
      if (::write(fds[1], &code, 1) != 1) ::_exit(1);
    }
    ::_exit(0);
  }
  ::close(fds[1]);
  std::vector<int> outcomes;
  for (char c; ::read(fds[0], &c, 1) == 1;) outcomes.push_back(c);
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (WIFSIGNALED(status)) outcomes.push_back(-WTERMSIG(status));
  return outcomes;
}

struct Tally {
  int identical = 0, errors = 0, changed = 0, probed_crashes = 0;
};

// Mutates the file at `path` o.mutants times and reads each mutant with `read`; fails the
// test on any signal, hang or other exception, and on a changed read unless allowed.
Tally Fuzz(const std::string& kind, const std::string& path, uint64_t seed,
           const std::function<bool()>& read, const FuzzOptions& o = {}) {
  const int mutants = o.mutants;
  const std::vector<char> original = Slurp(path);
  EXPECT_EQ(Classify(read), kIdentical) << kind << ": the unmutated file";
  std::vector<int> outcomes;
  while (static_cast<int>(outcomes.size()) < mutants) {
    const std::vector<int> more =
        ReadMutantsInChild(original, path, seed, static_cast<int>(outcomes.size()), o, read);
    if (more.empty()) break;  // the child died before its first mutant
    outcomes.insert(outcomes.end(), more.begin(), more.end());
  }
  EXPECT_EQ(static_cast<int>(outcomes.size()), mutants) << kind;
  Tally t;
  for (size_t i = 0; i < outcomes.size(); ++i) {
    const int r = outcomes[i];
    t.identical += r == kIdentical;
    t.errors += r == kCleanError || r == kProbedCrash;
    t.changed += r == kChanged;
    t.probed_crashes += r == kProbedCrash;
    if (r == kIdentical || r == kCleanError || r == kProbedCrash ||
        (r == kChanged && o.changes_allowed))
      continue;
    Rng rng(seed, i);
    std::vector<char> bytes = original;
    ADD_FAILURE() << kind << " mutant " << i << " (" << Mutate(rng, o, bytes) << "): "
                  << (r < 0 ? "signal " + std::to_string(-r) + (r == -SIGALRM ? " (hang)" : "")
                            : r == kChanged ? std::string("values changed silently")
                                            : std::string("not an apb::Error"));
  }
  Spit(path, original);
  std::printf("fuzz %s: %d mutants: %d identical, %d refused (%d after libhdf5 crashed in the "
              "probe), %d changed\n",
              kind.c_str(), mutants, t.identical, t.errors, t.probed_crashes, t.changed);
  return t;
}

nn::ApbPolicyConfig SmallPolicy() {
  nn::ApbPolicyConfig c;
  c.num_tasks = 2;
  c.obs_dim = 3;
  c.act_dim = 2;
  c.hidden = {4};
  return c;
}

// Random values in every tensor (not in the alignment padding between them, which no file
// stores).
void FillRandom(nn::ParamSet& p, uint64_t seed) {
  Rng rng(seed);
  for (const nn::TensorInfo& t : p.tensors())
    for (int64_t i = 0; i < t.size; ++i)
      p.values()[t.offset + i] = static_cast<float>(rng.Normal());
}

TEST(FuzzTest, ParameterCheckpoint) {
  const std::string path = Path("fuzz_checkpoint.h5");
  nn::ApbPolicy pi(SmallPolicy());
  FillRandom(pi.params(), 1);
  nn::Adam adam(pi.params());
  adam.Step(pi.params());
  const CheckpointEntry saved[] = {{"actor", &pi.params(), &adam}};
  SaveCheckpoint(path, saved);
  Fuzz("checkpoint", path, 11, [&] {
    nn::ApbPolicy other(SmallPolicy());
    nn::Adam other_adam(other.params());
    const CheckpointEntry e[] = {{"actor", &other.params(), &other_adam}};
    LoadCheckpoint(path, e);
    auto same = [](std::span<const float> a, std::span<const float> b) {
      return std::equal(a.begin(), a.end(), b.begin(), b.end());
    };
    return same(other.params().values(), pi.params().values()) &&
           same(std::as_const(other_adam).m(), std::as_const(adam).m()) &&
           same(std::as_const(other_adam).v(), std::as_const(adam).v()) &&
           other_adam.step(0) == adam.step(0) && other_adam.step(1) == adam.step(1);
  });
}

TEST(FuzzTest, PolicyFile) {
  const std::string path = Path("fuzz_policy.h5");
  nn::ApbPolicy pi(SmallPolicy());
  FillRandom(pi.params(), 2);
  rl::SavePolicy(path, pi, {pi.config(), "point-reach", {0.5, -0.25}});
  Fuzz("policy", path, 12, [&] {
    const rl::LoadedPolicy p = rl::LoadPolicy(path);
    const nn::ApbPolicyConfig& c = p.info.config;
    return c.num_tasks == 2 && c.obs_dim == 3 && c.act_dim == 2 && c.hidden == SmallPolicy().hidden &&
           c.shared_backbone && p.info.family == "point-reach" &&
           p.info.params == std::vector<double>{0.5, -0.25} &&
           std::equal(p.policy->params().values().begin(), p.policy->params().values().end(),
                      pi.params().values().begin(), pi.params().values().end());
  });
}

TEST(FuzzTest, Dataset) {
  const std::string path = Path("fuzz_dataset.h5");
  const Dataset d = MakeData(40, 3, 2);
  DatasetOptions o;
  o.append.chunk_rows = 16;
  WriteDataset(path, d, o);
  const Dataset written = ReadDataset(path);
  Fuzz("dataset", path, 13, [&] { return SameBits(ReadDataset(path), written); });
}

TEST(FuzzTest, StateSample) {
  const std::string path = Path("fuzz_states.h5");
  StateSample s{2, 5, 3, {}};
  Rng rng(4);
  for (int i = 0; i < 30; ++i) s.states.push_back(static_cast<float>(rng.Normal()));
  WriteStateSample(path, s);
  Fuzz("state sample", path, 14, [&] {
    const StateSample r = ReadStateSample(path);
    return r.num_tasks == 2 && r.per_task == 5 && r.obs_dim == 3 && BitEqual(r.states, s.states);
  });
}

TEST(FuzzTest, Curve) {
  const std::string path = Path("fuzz_curve.h5");
  Curve c;
  c.steps = {100, 200, 300};
  c.returns = {{1.5, -2.0}, {3.0, 4.25}, {-0.5, 8.0}};
  c.attributes = {{"config", "family = \"point-reach\""}};
  WriteCurveHdf5(path, c);
  Fuzz("curve", path, 15, [&] {
    const Curve r = ReadCurveHdf5(path);
    return r.steps == c.steps && r.returns == c.returns;
  });
}

// h5py's default format, as earlier apb versions wrote datasets.
std::string WriteLegacyDataset(const std::string& name) {
  const std::string path = Path(name);
  const std::string script = std::string(APB_DATA_DIR) + "/../scripts/write_legacy_dataset.py";
  EXPECT_EQ(std::system(("/usr/bin/python3 " + script + " " + path).c_str()), 0)
      << "needs /usr/bin/python3 with h5py";
  return path;
}

TEST(FuzzTest, DatasetWithoutChecksumsNeverCrashes) {
  const std::string path = WriteLegacyDataset("fuzz_legacy.h5");
  const Dataset written = ReadDataset(path);
  FuzzOptions o;
  o.mutants = 150;
  o.changes_allowed = true;
  const Tally t = Fuzz("dataset without checksums", path, 16,
                       [&] { return SameBits(ReadDataset(path), written); }, o);
  EXPECT_GT(t.errors, 0);
}

// The enum datatype of `terminals` (issue 18, defect 8): libhdf5 1.10.8 crashes in H5Dopen on
// many corruptions of it in an unchecksummed file; apb refuses them instead.
TEST(FuzzTest, ACorruptEnumTypeWithoutChecksumsIsRefusedNotACrash) {
  const std::string path = WriteLegacyDataset("fuzz_enum.h5");
  const Dataset written = ReadDataset(path);
  const std::vector<char> bytes = Slurp(path);
  const std::string falses = "FALSE";
  const auto at = std::search(bytes.begin(), bytes.end(), falses.begin(), falses.end());
  ASSERT_NE(at, bytes.end());
  FuzzOptions o;
  o.mutants = 150;
  o.changes_allowed = true;
  o.begin = static_cast<size_t>(at - bytes.begin()) - 40;  // the type message around it
  o.end = o.begin + 60;
  Fuzz("enum type without checksums", path, 17,
       [&] { return SameBits(ReadDataset(path), written); }, o);
}

}  // namespace
}  // namespace apb::storage
