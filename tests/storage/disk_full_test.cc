// Every writer on a full disk (issue 18, defect 1): it fails with an apb::Error naming the file,
// never a signal, keeps the previous file byte for byte, and leaves no temporary file. The
// disk is a 256 KiB tmpfs where the test may mount one (root, as in CI), else the writer runs
// with RLIMIT_FSIZE (writes past 128 KiB fail with EFBIG). Each write runs in a child process.
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "nn/apb_policy.h"
#include "rl/policy_file.h"
#include "rl/algos/td3_learner.h"
#include "storage/curve_file.h"
#include "storage/minari.h"
#include "storage/param_checkpoint.h"
#include "storage/state_sample.h"
#include "storage/storage_test_util.h"

namespace apb::storage {
namespace {

namespace fs = std::filesystem;

std::string Contents(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

class DiskFullTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/apb_disk_full_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // APB_TEST_NO_TMPFS=1 exercises the RLIMIT_FSIZE fallback where mounting would work
    tmpfs_ = std::getenv("APB_TEST_NO_TMPFS") == nullptr &&
             ::mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=256k") == 0;
  }
  void TearDown() override {
    if (tmpfs_) ::umount2(dir_.c_str(), MNT_DETACH);
    fs::remove_all(dir_);
  }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  // Runs `write` in a child on the full disk and expects an apb::Error naming `target`, the
  // files `keep` unchanged, and nothing else new in the directory.
  void ExpectCleanFailure(const std::string& target, const std::function<void()>& write,
                          std::vector<std::string> keep) {
    std::vector<std::string> before;
    for (const std::string& k : keep) before.push_back(Contents(k));
    const std::vector<std::string> listing = List();
    const pid_t pid = ::fork();
    if (pid == 0) {
      if (!tmpfs_) {
        ::signal(SIGXFSZ, SIG_IGN);  // EFBIG instead of death
        const rlimit limit{128 << 10, 128 << 10};
        ::setrlimit(RLIMIT_FSIZE, &limit);
      }
      int code = 3;  // the write succeeded: the disk was not full enough
      try {
        write();
      } catch (const Error& e) {
        code = std::string(e.what()).find(target) != std::string::npos ? 1 : 2;
        std::fprintf(stderr, "(expected) %s\n", e.what());
      } catch (...) {
        code = 4;
      }
      ::_exit(code);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_FALSE(WIFSIGNALED(status)) << "signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 1)
        << "2: the error names no file, 3: no error, 4: not an apb::Error ("
        << (tmpfs_ ? "tmpfs" : "RLIMIT_FSIZE") << ")";
    for (size_t i = 0; i < keep.size(); ++i)
      EXPECT_EQ(Contents(keep[i]), before[i]) << keep[i] << " changed";
    EXPECT_EQ(List(), listing) << "temporary files left behind";
  }

  // Every path under the directory, sorted.
  std::vector<std::string> List() const {
    std::vector<std::string> out;
    for (const auto& e : fs::recursive_directory_iterator(dir_)) out.push_back(e.path().string());
    std::sort(out.begin(), out.end());
    return out;
  }

  std::string dir_;
  bool tmpfs_ = false;
};

nn::ApbPolicyConfig Policy(int64_t width) {
  nn::ApbPolicyConfig c;
  c.obs_dim = 17;
  c.act_dim = 6;
  c.hidden = {width, width};
  return c;
}

TEST_F(DiskFullTest, ParameterCheckpoint) {
  const std::string path = Path("checkpoint.h5");
  nn::ApbPolicy small(Policy(4)), big(Policy(256));
  const CheckpointEntry a[] = {{"actor", &small.params(), nullptr}};
  SaveCheckpoint(path, a);
  nn::Adam adam(big.params());
  const CheckpointEntry b[] = {{"actor", &big.params(), &adam}};  // ~0.9 MB
  ExpectCleanFailure(path, [&] { SaveCheckpoint(path, b); }, {path});
}

TEST_F(DiskFullTest, PolicyFile) {
  const std::string path = Path("policy.h5");
  nn::ApbPolicy small(Policy(4)), big(Policy(512));
  rl::SavePolicy(path, small, {small.config(), "halfcheetah", {0.0}});
  ExpectCleanFailure(path, [&] { rl::SavePolicy(path, big, {big.config(), "halfcheetah", {0.0}}); },
                     {path});
}

TEST_F(DiskFullTest, RunCheckpointOfTheTrainer) {
  const std::string path = Path("run_checkpoint.h5");
  std::ofstream(path) << "the previous checkpoint";
  rl::Td3RunConfig r;
  r.loop.family = "halfcheetah";
  r.loop.params = {0.0, 0.0};
  r.loop.buffer_size = 1000;
  const auto loop = rl::MakeTd3Loop(r);  // 256-256 networks with Adam: several MB
  ExpectCleanFailure(path, [&] { loop->SaveCheckpoint(path, {"run", "run"}); }, {path});
}

TEST_F(DiskFullTest, DatasetWriterAndAppend) {
  const std::string path = Path("demos.h5");
  DatasetOptions small;
  small.append.chunk_rows = 20;  // a whole 16384-row chunk would not fit
  WriteDataset(path, MakeData(20), small);
  const Dataset big = MakeData(20000);  // 3.3 MB
  ExpectCleanFailure(path, [&] { WriteDataset(path, big); }, {path});
  ExpectCleanFailure(path, [&] {
    auto w = DatasetWriter::Append(path);
    w->Add(big.observations, big.actions, big.rewards, big.next_observations, big.terminals,
           big.timeouts, big.size());
    w->Close();
  }, {path});
  EXPECT_EQ(ReadDataset(path).size(), 20);
}

TEST_F(DiskFullTest, StateSampleAndCurves) {
  const std::string states = Path("replay_states.h5"), curve = Path("curve.h5"),
                    csv = Path("curve.csv");
  WriteStateSample(states, {1, 1, 2, {1.0f, 2.0f}});
  StateSample big{30, 2000, 17, std::vector<float>(30 * 2000 * 17, 0.5f)};  // 4 MB
  ExpectCleanFailure(states, [&] { WriteStateSample(states, big); }, {states});
  Curve c;
  c.steps = {1};
  c.returns = {{2.0}};
  WriteCurveHdf5(curve, c);
  WriteCurveCsv(csv, c);
  for (int64_t i = 0; i < 100000; ++i) {
    c.steps.push_back(i);
    c.returns.push_back({1.0 * i});
  }
  ExpectCleanFailure(curve, [&] { WriteCurveHdf5(curve, c); }, {curve});
  ExpectCleanFailure(csv, [&] { WriteCurveCsv(csv, c); }, {csv});
}

TEST_F(DiskFullTest, MinariExport) {
  const std::string out = Path("minari");
  ExportMinari(MakeData(10), "apb-test-v0", out);
  ExpectCleanFailure(out, [&] { ExportMinari(MakeData(20000), "apb-test-v0", out); },
                     {out + "/data/main_data.hdf5", out + "/data/metadata.json"});
}

}  // namespace
}  // namespace apb::storage
