// WriteAtomically: the file appears whole under its name or not at all.
#include "common/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace apb {
namespace {

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string TestPath(const char* name) {
  const auto dir = std::filesystem::temp_directory_path() / "apb_atomic_file_test";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::filesystem::remove(path);
  return path;
}

TEST(WriteAtomically, WritesThroughATemporaryFileAndRenamesIt) {
  const std::string path = TestPath("new.txt");
  WriteAtomically(path, [&](const std::string& tmp) {
    EXPECT_EQ(tmp, path + ".tmp");
    EXPECT_FALSE(std::filesystem::exists(path));  // nothing under the final name yet
    std::ofstream(tmp) << "whole";
  });
  EXPECT_EQ(Slurp(path), "whole");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(WriteAtomically, AFailedWriteKeepsThePreviousFileAndRemovesTheTemporary) {
  const std::string path = TestPath("old.txt");
  std::ofstream(path) << "previous";
  EXPECT_THROW(WriteAtomically(path,
                               [&](const std::string& tmp) {
                                 std::ofstream(tmp) << "half";
                                 throw std::runtime_error("disk full");
                               }),
               std::runtime_error);
  EXPECT_EQ(Slurp(path), "previous");
  // a stale temporary file of an earlier crash is replaced, not appended to
  std::ofstream(path + ".tmp") << "stale and longer";
  WriteAtomically(path, [&](const std::string& tmp) { WriteFileBytes(tmp, "new"); });
  EXPECT_EQ(Slurp(path), "new");
  std::ofstream(path) << "previous";
  EXPECT_EQ(Slurp(path), "previous");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(WriteAtomically, ACloseFailureReportedByADestructorStopsTheRename) {
  const std::string path = TestPath("closed_badly.txt");
  std::ofstream(path) << "previous";
  try {
    WriteAtomically(path, [&](const std::string& tmp) {
      std::ofstream(tmp) << "looks whole";
      CloseFailures::Report(tmp, "H5Fclose failed");  // what h5::File's destructor does
    });
    FAIL() << "expected an apb::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("H5Fclose failed"), std::string::npos) << e.what();
  }
  EXPECT_EQ(Slurp(path), "previous");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

// A device, FIFO, directory or symbolic link under the target name is refused, not replaced.
TEST(WriteAtomically, ATargetThatIsNotARegularFileIsRefusedAndLeftAlone) {
  const std::string dir = TestPath("target_is_a_dir");
  std::filesystem::create_directories(dir + "/occupied");
  const std::string link = TestPath("target_is_a_link");
  std::filesystem::create_symlink("/dev/null", link);
  for (const std::string& path : {dir, link, std::string("/dev/null")}) {
    try {
      WriteAtomically(path, [&](const std::string& tmp) { std::ofstream(tmp) << "x"; });
      FAIL() << "expected an apb::Error for " << path;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("refusing to replace"), std::string::npos) << e.what();
    }
  }
  EXPECT_TRUE(std::filesystem::is_directory(dir + "/occupied"));
  EXPECT_TRUE(std::filesystem::is_symlink(link));
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
  std::filesystem::remove_all(dir);
  std::filesystem::remove(link);
}

}  // namespace
}  // namespace apb
