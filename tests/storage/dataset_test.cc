// Dataset files: bit-exact round trips in every layout (many chunks), the layout attribute, the
// h5py reader on every layout, rejection of truncated, corrupted, wrong-dtype, wrong-shape,
// missing-key and mislabelled files, and appending after a simulated crash. Hostile inputs:
// dataset_reader_test.cc.
#include "storage/dataset.h"

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/error.h"
#include "storage/storage_test_util.h"

namespace apb::storage {
namespace {

// Every layout DatasetOptions::FromLayout offers (one gzip level stands for all).
const char* kLayouts[] = {"none",          "none+fletcher32",          "gzip4", "gzip4+fletcher32",
                          "shuffle-gzip1", "shuffle-gzip1+fletcher32"};

TEST(DatasetTest, EveryLayoutRoundTripsBitExactlyAndIsRecorded) {
  const Dataset d = MakeData(103);
  for (const char* layout : kLayouts) {
    SCOPED_TRACE(layout);
    DatasetOptions o = DatasetOptions::FromLayout(layout);
    EXPECT_EQ(o.Layout(), layout);
    o.append.chunk_rows = 7;  // 103 rows: many chunks and a partial last one
    const std::string path = Path(std::string("rt-") + layout + ".h5");
    WriteDataset(path, d, o);
    EXPECT_FALSE(std::filesystem::exists(path + ".partial"));
    const Dataset back = ReadDataset(path);
    ExpectSame(d, back);
    EXPECT_EQ(back.layout, layout);
    const h5::File f = h5::File::OpenReadOnly(path);
    EXPECT_EQ(f.ReadStringAttribute("/", "layout"), layout);
    const h5::AppendOptions filters = h5::DatasetFilters(f, "observations");
    EXPECT_EQ(filters.chunk_rows, 7);
    EXPECT_EQ(filters.fletcher32, o.append.fletcher32);
    EXPECT_EQ(filters.deflate_level, o.append.deflate_level);
    EXPECT_EQ(filters.shuffle, o.append.shuffle);
  }
  // the default: uncompressed, no checksum
  EXPECT_EQ(DatasetOptions().Layout(), "none");
  for (const char* bad : {"lz4", "gzip0", "gzip10", "shuffle-none", "+fletcher32", "fletcher32",
                          "none+fletcher32+fletcher32"}) {
    const std::string msg = ErrorOf([&] { DatasetOptions::FromLayout(bad, "--compression"); });
    EXPECT_NE(msg.find("--compression"), std::string::npos) << bad;
    EXPECT_NE(msg.find(bad), std::string::npos) << msg;
  }
}

TEST(DatasetTest, ALayoutAttributeThatDoesNotMatchTheFiltersIsRejected) {
  const std::string path = Path("mislabelled.h5");
  WriteDataset(path, MakeData(30));
  {
    h5::File f = h5::File::OpenReadWrite(path);
    h5::SetStringAttribute(f, "/", "layout", "none+fletcher32");
  }
  std::string msg = ErrorOf([&] { ReadDataset(path); });
  EXPECT_NE(msg.find("mislabelled.h5"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'observations'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'layout'"), std::string::npos) << msg;
  {
    h5::File f = h5::File::OpenReadWrite(path);
    h5::SetStringAttribute(f, "/", "layout", "zstd");
  }
  msg = ErrorOf([&] { ReadDataset(path); });
  EXPECT_NE(msg.find("attribute 'layout'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("zstd"), std::string::npos) << msg;
  {  // files written before the attribute existed are still read
    h5::File f = h5::File::OpenReadWrite(path);
    H5Adelete(f.id(), "layout");
  }
  EXPECT_EQ(ReadDataset(path).layout, "");
}

TEST(DatasetTest, H5pyReadsExactlyTheDocumentedLayout) {
  const std::string script = std::string(APB_DATA_DIR) + "/../scripts/check_dataset.py";
  auto check = [&](const std::string& file, const std::string& args) {
    return std::system(("/usr/bin/python3 " + script + " " + file + " " + args).c_str());
  };
  // fails (not skips) when /usr/bin/python3 or h5py is missing: exit 3 or 127
  for (const char* layout : kLayouts) {
    const std::string path = Path(std::string("py-") + layout + ".h5");
    WriteDataset(path, MakeData(50, 17, 6), DatasetOptions::FromLayout(layout));
    EXPECT_EQ(check(path, "50 17 6"), 0) << layout;
  }
  // the checker itself can fail: wrong expected shape, a mislabelled layout, an extra key
  const std::string path = Path("py-none.h5");
  EXPECT_NE(check(path, "50 17 5 2>/dev/null"), 0);
  {
    h5::File f = h5::File::OpenReadWrite(path);
    h5::SetStringAttribute(f, "/", "layout", "gzip4");
  }
  EXPECT_NE(check(path, "2>/dev/null"), 0);
  {
    h5::File f = h5::File::OpenReadWrite(path);
    h5::SetStringAttribute(f, "/", "layout", "none");
    const float x[] = {1.0f};
    f.Write<float>("extra", x, {1});
  }
  EXPECT_NE(check(path, "2>/dev/null"), 0);
  // and a value changed without its crc32c (the checker computes the CRC itself)
  WriteDataset(path, MakeData(50, 17, 6));
  {
    h5::File f = h5::File::OpenReadWrite(path);
    h5::Id ds = f.OpenDataset("rewards");
    const hsize_t at[1] = {7}, one[1] = {1};
    h5::Id space(H5Dget_space(ds.get()), H5Sclose), mem(H5Screate_simple(1, one, nullptr), H5Sclose);
    H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, at, nullptr, one, nullptr);
    const float x = 42.0f;
    ASSERT_GE(H5Dwrite(ds.get(), H5T_NATIVE_FLOAT, mem.get(), space.get(), H5P_DEFAULT, &x), 0);
  }
  EXPECT_NE(check(path, "50 17 6 2>/dev/null"), 0);
}

// Flipped data bytes fail on read in every layout: each dataset's CRC-32C is checked by the
// reader (and Fletcher-32 per chunk by HDF5 where the layout asks for it).
TEST(DatasetTest, TruncatedAndCorruptedFilesAreRejected) {
  for (const char* layout : {"none", "none+fletcher32"}) {
    SCOPED_TRACE(layout);
    const std::string good = Path(std::string("good-") + layout + ".h5");
    // two full chunks, so the flip cannot land in the unused end of a partial chunk
    WriteDataset(good, MakeData(2 * 16384), DatasetOptions::FromLayout(layout));
    const auto size = std::filesystem::file_size(good);
    const std::string trunc = Path("trunc.h5"), corrupt = Path("corrupt.h5");
    std::filesystem::copy_file(good, trunc, std::filesystem::copy_options::overwrite_existing);
    std::filesystem::resize_file(trunc, size / 2);
    EXPECT_NE(ErrorOf([&] { ReadDataset(trunc); }).find("trunc.h5"), std::string::npos);
    // flip bytes in the middle: inside float data
    std::filesystem::copy_file(good, corrupt, std::filesystem::copy_options::overwrite_existing);
    {
      std::fstream f(corrupt, std::ios::in | std::ios::out | std::ios::binary);
      f.seekp(static_cast<std::streamoff>(size / 2));
      const char junk[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
      f.write(junk, sizeof junk);
    }
    const std::string msg = ErrorOf([&] { ReadDataset(corrupt); });
    EXPECT_NE(msg.find("corrupt.h5"), std::string::npos) << msg;
    EXPECT_NE(msg.find("checksum"), std::string::npos) << msg;
  }
  EXPECT_NE(ErrorOf([&] { ReadDataset(Path("nonexistent.h5")); }).find("no such file"),
            std::string::npos);
}

// Replaces dataset `key` of a good file by `replace` and returns the reader's error.
template <class Replace>
std::string ErrorAfterEdit(const std::string& name, const std::string& key, Replace replace) {
  WriteDataset(Path(name), MakeData(30));
  {
    h5::File f = h5::File::OpenReadWrite(Path(name));
    H5Ldelete(f.id(), key.c_str(), H5P_DEFAULT);
    replace(f);
  }
  return ErrorOf([&] { ReadDataset(Path(name)); });
}

TEST(DatasetTest, WrongDtypeShapeAndMissingKeysAreRejected) {
  std::string msg = ErrorAfterEdit("dtype.h5", "rewards", [](h5::File& f) {
    const std::vector<double> r(30, 1.0);
    f.Write<double>("rewards", r, {30});
  });
  EXPECT_NE(msg.find("dtype.h5"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'rewards'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("float32"), std::string::npos) << msg;
  msg = ErrorAfterEdit("shape.h5", "actions", [](h5::File& f) {
    const std::vector<float> a(30 * 5, 1.0f);
    f.Write<float>("actions", a, {30, 5});
  });
  EXPECT_NE(msg.find("'actions'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("(30 x 6)"), std::string::npos) << msg;
  msg = ErrorAfterEdit("missing.h5", "terminals", [](h5::File&) {});
  EXPECT_NE(msg.find("'terminals'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing"), std::string::npos) << msg;
  msg = ErrorAfterEdit("starts.h5", "episode_starts", [](h5::File& f) {
    const std::vector<int64_t> s = {0, 3, 5, 10, 15, 20};
    f.Write<int64_t>("episode_starts", s, {6});
  });
  EXPECT_NE(msg.find("'episode_starts'"), std::string::npos) << msg;
}

TEST(DatasetTest, AppendAfterASimulatedCrashLeavesAReadableFile) {
  const std::string path = Path("append.h5");
  std::filesystem::remove(path);
  const Dataset all = MakeData(40);
  auto rows = [&](int64_t b, int64_t e, DatasetWriter& w) {
    const int64_t ds = all.info.obs_dim, da = all.info.act_dim;
    w.Add({all.observations.data() + b * ds, size_t(e - b) * ds},
          {all.actions.data() + b * da, size_t(e - b) * da}, {all.rewards.data() + b, size_t(e - b)},
          {all.next_observations.data() + b * ds, size_t(e - b) * ds},
          {all.terminals.data() + b, size_t(e - b)}, {all.timeouts.data() + b, size_t(e - b)},
          e - b);
  };
  {  // a run that crashes before Close leaves nothing under the final name
    auto w = DatasetWriter::Create(path, all.info);
    rows(0, 12, *w);
    w->Flush();
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_NE(ErrorOf([&] { ReadDataset(path + ".partial"); }).find("incomplete"),
            std::string::npos);
  auto w = DatasetWriter::Create(path, all.info);
  rows(0, 12, *w);  // ends mid-episode (row 11 of an episode 10..14)
  w->Close();
  {  // an append that crashes: the file keeps its 12 rows
    auto a = DatasetWriter::Append(path);
    rows(12, 30, *a);
    a->Flush();
  }
  EXPECT_EQ(ReadDataset(path).size(), 12);
  auto a = DatasetWriter::Append(path);
  rows(12, 40, *a);
  a->Close();
  ExpectSame(all, ReadDataset(path));
}

TEST(DatasetTest, AddRejectsMismatchedBuffers) {
  const Dataset d = MakeData(4);
  auto w = DatasetWriter::Create(Path("bad_add.h5"), d.info);
  EXPECT_THROW(w->Add(d.observations, d.actions, d.rewards, d.next_observations, d.terminals,
                      d.timeouts, 3),
               Error);
}

}  // namespace
}  // namespace apb::storage
