// ReadDataset on hostile input: values of another type (refused by name, not converted),
// extents the file cannot hold (refused before allocating), chunks lost from the index,
// non-finite values, non-bool flags, special files; and files of other writers (h5py's
// default format, as earlier apb versions wrote) still read.
#include <sys/stat.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "storage/crc32c.h"
#include "storage/dataset.h"
#include "storage/hdf5_integrity.h"
#include "storage/storage_test_util.h"

namespace apb::storage {
namespace {

// Overwrites dataset `key` (float32) of `path` with `edit(values)` and a matching CRC, as a
// writer that stores such values would.
template <class Edit>
void EditFloats(const std::string& path, const std::string& key, Edit edit) {
  h5::File f = h5::File::OpenReadWrite(path);
  std::vector<float> v = f.ReadAll<float>(key, nullptr);
  edit(v);
  h5::Id ds = f.OpenDataset(key);
  ASSERT_GE(H5Dwrite(ds.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
  h5::WriteChecksum(f, key, ds.get(), Crc32c(0, v.data(), v.size() * sizeof(float)));
  f.Close();
}

TEST(DatasetReaderTest, NewFilesHaveChecksummedMetadataAndValueChecksums) {
  const std::string path = Path("format.h5");
  WriteDataset(path, MakeData(40));
  std::ifstream in(path, std::ios::binary);
  char head[9] = {};
  in.read(head, 9);
  EXPECT_GE(static_cast<int>(head[8]), 2) << "superblock version: no metadata checksums";
  const h5::File f = h5::File::OpenReadOnly(path);
  EXPECT_TRUE(f.checksummed());
  EXPECT_EQ(f.ReadStringAttribute("/", "integrity"), "crc32c");
}

TEST(DatasetReaderTest, ValuesOfAnotherTypeAreRefusedByName) {
  const std::string path = Path("int32.h5");
  WriteDataset(path, MakeData(30));
  {
    h5::File f = h5::File::OpenReadWrite(path);
    H5Ldelete(f.id(), "observations", H5P_DEFAULT);
    const std::vector<int32_t> v(30 * 17, 1);
    f.Write<int32_t>("observations", v, {30, 17});
    f.Close();
  }
  const std::string msg = ErrorOf([&] { ReadDataset(path); });
  EXPECT_NE(msg.find("'observations'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("stored as int32, expected float32"), std::string::npos) << msg;
}

TEST(DatasetReaderTest, AnExtentTheFileCannotHoldIsRefusedBeforeAllocating) {
  const std::string path = Path("extent.h5");
  WriteDataset(path, MakeData(30));
  {  // declare 2^40 rows: unwritten chunks would read as fill values (or take 2.7 TB)
    h5::File f = h5::File::OpenReadWrite(path);
    for (const char* key : {"observations", "next_observations"}) {
      h5::Id ds = f.OpenDataset(key);
      const hsize_t dims[2] = {hsize_t{1} << 40, 17};
      ASSERT_GE(H5Dset_extent(ds.get(), dims), 0);
    }
    h5::SetIntAttribute(f, "/", "num_transitions", int64_t{1} << 40);
    f.Close();
  }
  const std::string msg = ErrorOf([&] { ReadDataset(path); });
  EXPECT_NE(msg.find("'observations'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("chunks are stored"), std::string::npos) << msg;
}

TEST(DatasetReaderTest, NonFiniteValuesAreRefused) {
  const Dataset d = MakeData(30);
  for (const char* key : {"observations", "next_observations", "actions", "rewards"}) {
    const std::string path = Path(std::string("nan-") + key + ".h5");
    WriteDataset(path, d);
    EditFloats(path, key, [](std::vector<float>& v) { v[v.size() / 2] = NAN; });
    const std::string msg = ErrorOf([&] { ReadDataset(path); });
    EXPECT_NE(msg.find(std::string("'") + key + "'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("not finite"), std::string::npos) << msg;
  }
  // and the writer never stores them
  Dataset bad = d;
  bad.rewards[3] = INFINITY;
  const std::string msg = ErrorOf([&] { WriteDataset(Path("inf.h5"), bad); });
  EXPECT_NE(msg.find("'rewards' of added row 3"), std::string::npos) << msg;
}

TEST(DatasetReaderTest, SpecialFilesAreRefusedBeforeOpening) {
  const std::string fifo = Path("fifo.h5");
  std::filesystem::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string msg = ErrorOf([&] { ReadDataset(fifo); });  // would block in open() forever
  EXPECT_NE(msg.find("is a FIFO, not a regular file"), std::string::npos) << msg;
  msg = ErrorOf([&] { ReadDataset("/dev/zero"); });
  EXPECT_NE(msg.find("character device"), std::string::npos) << msg;
  msg = ErrorOf([&] { ReadDataset(::testing::TempDir()); });
  EXPECT_NE(msg.find("is a directory"), std::string::npos) << msg;
  // and writers never replace them (as root, --out /dev/null would become a regular file)
  const Dataset d = MakeData(10);
  msg = ErrorOf([&] { WriteDataset(fifo, d); });
  EXPECT_NE(msg.find("refusing to replace it"), std::string::npos) << msg;
  const std::string link = Path("link.h5");
  std::filesystem::remove(link);
  std::filesystem::create_symlink("/dev/null", link);
  msg = ErrorOf([&] { WriteDataset(link, d); });
  EXPECT_NE(msg.find("is a symbolic link"), std::string::npos) << msg;
  msg = ErrorOf([&] { WriteDataset("/dev/null", d); });
  EXPECT_NE(msg.find("character device"), std::string::npos) << msg;
  struct stat st {};
  ASSERT_EQ(::lstat(link.c_str(), &st), 0);
  EXPECT_TRUE(S_ISLNK(st.st_mode));
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  std::filesystem::remove(fifo);
  std::filesystem::remove(link);
}

// A dataset written by h5py in its default (pre-1.10, unchecksummed) format, as D4RL tools
// and earlier apb versions wrote them: still read, values exact.
TEST(DatasetReaderTest, FilesOfOtherWritersWithoutChecksumsAreRead) {
  const std::string path = Path("h5py.h5");
  const std::string script = std::string(APB_DATA_DIR) + "/../scripts/write_legacy_dataset.py";
  ASSERT_EQ(std::system(("/usr/bin/python3 " + script + " " + path).c_str()), 0)
      << "needs /usr/bin/python3 with h5py";
  const Dataset d = ReadDataset(path);
  EXPECT_FALSE(h5::File::OpenReadOnly(path).checksummed());
  ASSERT_EQ(d.size(), 12);
  EXPECT_EQ(d.info.obs_dim, 3);
  EXPECT_EQ(d.observations[4], 2.0f);  // row 1, column 1: 1 + 1
  EXPECT_EQ(d.episode_starts, (std::vector<int64_t>{0, 5}));
  EXPECT_EQ(d.terminals[4], 1);
}

}  // namespace
}  // namespace apb::storage
