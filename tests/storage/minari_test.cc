// Minari export: one group per episode with T+1 observations (the last is the final next
// observation), T actions/rewards/terminations/truncations, and the dataset metadata; the
// directory loads as Minari 0.4 and 0.5 load it (scripts/check_minari.py), and is replaced
// whole.
#include "storage/minari.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include "common/error.h"
#include "storage/hdf5_append.h"
#include "storage/storage_test_util.h"

namespace apb::storage {
namespace {

using h5::Shape;

Dataset TwoEpisodes() {
  Dataset d;
  d.info = {"point-reach", 0.5, 1, "test \"quoted\" \\ source", 3, APB_VERSION, 2, 1};
  // episodes: rows 0..2 (timeout), rows 3..4 (terminal)
  for (int r = 0; r < 5; ++r) {
    d.observations.insert(d.observations.end(), {float(r), float(-r)});
    d.next_observations.insert(d.next_observations.end(), {float(r) + 0.5f, float(-r) - 0.5f});
    d.actions.push_back(0.1f * r);
    d.rewards.push_back(float(r));
  }
  d.terminals = {0, 0, 0, 0, 1};
  d.timeouts = {0, 0, 1, 0, 0};
  d.episode_starts = {0, 3};
  return d;
}

// scripts/check_minari.py's exit status on `dir` (3: h5py missing).
int CheckMinari(const std::string& dir, const std::string& args = "") {
  const std::string script = std::string(APB_DATA_DIR) + "/../scripts/check_minari.py";
  const int rc = std::system(("/usr/bin/python3 " + script + " " + dir + " " + args).c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(MinariTest, EpisodesHaveTPlusOneObservationsAndTheMetadata) {
  const Dataset d = TwoEpisodes();
  const std::string dir = ::testing::TempDir() + "/minari";
  ExportMinari(d, "apb-test-v0", dir);
  EXPECT_TRUE(std::filesystem::exists(dir + "/data/metadata.json"));
  const h5::File f = h5::File::OpenReadOnly(dir + "/data/main_data.hdf5");
  EXPECT_EQ(f.ReadIntAttribute("/", "total_episodes"), 2);
  EXPECT_EQ(f.ReadIntAttribute("/", "total_steps"), 5);
  EXPECT_EQ(f.ReadStringAttribute("/", "dataset_id"), "apb-test-v0");
  Shape shape;
  const std::vector<float> obs1 = f.ReadAll<float>("episode_1/observations", &shape);
  EXPECT_EQ(shape, (Shape{3, 2}));
  EXPECT_EQ(obs1, (std::vector<float>{3, -3, 4, -4, 4.5f, -4.5f}));
  EXPECT_EQ(f.DatasetShape("episode_0/actions"), (Shape{3, 1}));
  EXPECT_EQ(f.DatasetShape("episode_0/rewards"), Shape{3});
  EXPECT_EQ(h5::DatasetDType(f, "episode_1/terminations"), h5::DType::kBool);
  std::vector<uint8_t> term(2), trunc(3);
  h5::ReadRaw(f, "episode_1/terminations", h5::DType::kBool, term.data());
  h5::ReadRaw(f, "episode_0/truncations", h5::DType::kBool, trunc.data());
  EXPECT_EQ(term, (std::vector<uint8_t>{0, 1}));
  EXPECT_EQ(trunc, (std::vector<uint8_t>{0, 0, 1}));
  EXPECT_EQ(f.ReadIntAttribute("episode_1", "total_steps"), 2);
  Dataset empty = d;
  empty.episode_starts.clear();
  EXPECT_THROW(ExportMinari(empty, "apb-x-v0", dir + "2"), Error);
}

TEST(MinariTest, BothMinariLoadersAcceptTheExport) {
  const std::string dir = ::testing::TempDir() + "/minari_load";
  ExportMinari(TwoEpisodes(), DefaultMinariId("point-reach"), dir);
  const int rc = CheckMinari(dir, "2 5");
  if (rc == 3) GTEST_SKIP() << "/usr/bin/python3 has no h5py/numpy: the Minari layout is unchecked";
  EXPECT_EQ(rc, 0);
  // the checker fails where a loader would: no metadata.json (0.5), a bytes dataset_id (0.4)
  std::filesystem::remove(dir + "/data/metadata.json");
  EXPECT_EQ(CheckMinari(dir, "2>/dev/null"), 1);
  ExportMinari(TwoEpisodes(), "apb-test-v0", dir);
  {
    h5::File f = h5::File::OpenReadWrite(dir + "/data/main_data.hdf5");
    H5Adelete(f.id(), "dataset_id");
    f.WriteAttribute("/", "dataset_id", std::string("apb-test-v0"));  // fixed-length: bytes
    f.Close();
  }
  EXPECT_EQ(CheckMinari(dir, "2>/dev/null"), 1);
}

TEST(MinariTest, IdsEitherLoaderRejectsAndBadValuesAreRefused) {
  const std::string dir = ::testing::TempDir() + "/minari_bad";
  for (const char* id : {"apb/test-v0", "test-v0", "apb-test", "apb test-v0", ""}) {
    const std::string msg = ErrorOf([&] { ExportMinari(TwoEpisodes(), id, dir); });
    EXPECT_NE(msg.find("--dataset-id '" + std::string(id) + "'"), std::string::npos) << msg;
  }
  Dataset nan = TwoEpisodes();
  nan.rewards[2] = NAN;
  EXPECT_NE(ErrorOf([&] { ExportMinari(nan, "apb-test-v0", dir); }).find("non-finite"),
            std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir + "/data"));
}

TEST(MinariTest, AnExportReplacesThePreviousOneWhole) {
  const std::string dir = ::testing::TempDir() + "/minari_replace";
  std::filesystem::remove_all(dir);
  ExportMinari(TwoEpisodes(), "apb-test-v0", dir);
  Dataset one = TwoEpisodes();
  one.episode_starts = {0};
  one.terminals = {0, 0, 0, 0, 1};
  one.timeouts = {0, 0, 0, 0, 0};
  ExportMinari(one, "apb-test-v0", dir);
  const h5::File f = h5::File::OpenReadOnly(dir + "/data/main_data.hdf5");
  EXPECT_EQ(f.ReadIntAttribute("/", "total_episodes"), 1);
  EXPECT_FALSE(f.Exists("episode_1"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/data.partial"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/data.old"));
  // a symbolic link in place of DIR/data is not followed or replaced
  const std::string linked = ::testing::TempDir() + "/minari_link";
  std::filesystem::remove_all(linked);
  std::filesystem::create_directories(linked);
  std::filesystem::create_directory_symlink(dir + "/data", linked + "/data");
  EXPECT_NE(ErrorOf([&] { ExportMinari(one, "apb-test-v0", linked); }).find("symbolic link"),
            std::string::npos);
}

}  // namespace
}  // namespace apb::storage
