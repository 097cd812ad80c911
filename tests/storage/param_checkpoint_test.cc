#include "storage/param_checkpoint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "nn/apb_policy.h"
#include "nn/twin_critic.h"
#include "storage/hdf5.h"
#include "nn/test_util.h"

namespace apb::storage {
namespace {

using namespace apb::nn;  // the parameter sets under test

namespace fs = std::filesystem;

ApbPolicyConfig Config(int tasks) {
  ApbPolicyConfig c;
  c.num_tasks = tasks;
  c.obs_dim = 5;
  c.act_dim = 3;
  c.hidden = {8, 8};
  return c;
}

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = (fs::temp_directory_path() /
             ("apb_ckpt_" + std::to_string(::getpid()) + "_" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".h5"))
                .string();
    Rng rng(81);
    for (const TensorInfo& t : pi_.params().tensors()) {
      testing::FillNormal(pi_.params().values().subspan(t.offset, t.size), rng);
      testing::FillNormal(pi_.params().grads().subspan(t.offset, t.size), rng, 0.1);
    }
    adam_.Step(pi_.params());
    adam_.Step(pi_.params());
    SaveCheckpoint(path_, entries_);
  }
  void TearDown() override { fs::remove(path_); }
  // Expect LoadCheckpoint into a fresh policy to throw a message containing every `parts`.
  void ExpectLoadFails(const std::vector<std::string>& parts) {
    ApbPolicy other(Config(2));
    const std::vector<float> before(other.params().values().begin(), other.params().values().end());
    Adam other_adam(other.params());
    const CheckpointEntry e[] = {{"actor", &other.params(), &other_adam}};
    try {
      LoadCheckpoint(path_, e);
      ADD_FAILURE() << "load succeeded";
    } catch (const Error& err) {
      for (const auto& part : parts) EXPECT_NE(std::string(err.what()).find(part), std::string::npos) << err.what();
    }
    EXPECT_TRUE(testing::BitEqual(before, {other.params().values().data(), other.params().values().size()}));
  }
  std::string path_;
  ApbPolicy pi_{Config(2)};
  Adam adam_{pi_.params()};
  std::vector<CheckpointEntry> entries_ = {{"actor", &pi_.params(), &adam_}};
};

TEST_F(CheckpointTest, RoundTripIsBitExact) {
  ApbPolicy other(Config(2));
  Adam other_adam(other.params());
  const CheckpointEntry e[] = {{"actor", &other.params(), &other_adam}};
  LoadCheckpoint(path_, e);
  EXPECT_TRUE(testing::BitEqual(pi_.params().values(), other.params().values()));
  EXPECT_TRUE(testing::BitEqual(std::as_const(adam_).m(), std::as_const(other_adam).m()));
  EXPECT_TRUE(testing::BitEqual(std::as_const(adam_).v(), std::as_const(other_adam).v()));
  EXPECT_EQ(other_adam.step(other.adapter_group()), 2);
}

TEST_F(CheckpointTest, LoadsOnlyTheBackboneIntoAOneTaskPolicy) {
  ApbPolicy one(Config(1));
  const CheckpointEntry e[] = {{"actor", &one.params(), nullptr}};
  LoadCheckpoint(path_, e, {"backbone"});
  const int t = one.params().FindTensor("f.1.weight");
  const int s = pi_.params().FindTensor("f.1.weight");
  EXPECT_EQ(0, std::memcmp(one.params().Value(t), pi_.params().Value(s), 64 * sizeof(float)));
  // the adapters' shapes differ (1 vs 2 tasks): loading them must fail
  EXPECT_THROW(LoadCheckpoint(path_, e), Error);
}

TEST_F(CheckpointTest, MissingNameIsRejected) {
  {
    h5::File f = h5::File::OpenReadWrite(path_);
    H5Ldelete(f.id(), "actor/params/f.0.bias", H5P_DEFAULT);
  }
  ExpectLoadFails({path_, "actor/params/f.0.bias", "missing"});
}

TEST_F(CheckpointTest, WrongShapeIsRejected) {
  ApbPolicy wide(Config(3));
  const CheckpointEntry e[] = {{"actor", &wide.params(), nullptr}};
  SaveCheckpoint(path_, e);
  ExpectLoadFails({path_, "actor/params/g.weight", "(3 x 5 x 5)", "expected (2 x 5 x 5)"});
}

TEST_F(CheckpointTest, WrongVersionIsRejected) {
  {
    h5::File f = h5::File::OpenReadWrite(path_);
    H5Adelete(f.id(), "format_version");
    f.WriteAttribute("/", "format_version", int64_t{99});
  }
  ExpectLoadFails({path_, "format_version 99"});
}

// Flip bytes in the middle of one dataset's stored values: its checksum must catch it.
TEST_F(CheckpointTest, CorruptDataIsRejected) {
  haddr_t offset = 0;
  const std::string name = "actor/params/f.1.weight";
  {
    h5::File f = h5::File::OpenReadOnly(path_);
    hid_t ds = H5Dopen2(f.id(), name.c_str(), H5P_DEFAULT);
    offset = H5Dget_offset(ds);
    ASSERT_NE(offset, HADDR_UNDEF);
    H5Dclose(ds);
  }
  {
    std::fstream file(path_, std::ios::in | std::ios::out | std::ios::binary);
    file.seekp(static_cast<std::streamoff>(offset + 40));
    const char garbage[4] = {0x12, 0x34, 0x56, 0x78};
    file.write(garbage, 4);
  }
  ExpectLoadFails({path_, name, "corrupt"});
}

// Replaces dataset `name` by one of `type` holding the same values, converted by HDF5: what
// another tool writing int32 or float16 weights produces.
void Rewrite(const std::string& path, const std::string& name, hid_t type) {
  h5::File f = h5::File::OpenReadWrite(path);
  const std::vector<float> v = f.ReadAll<float>(name, nullptr);
  const h5::Shape shape = f.DatasetShape(name);
  H5Ldelete(f.id(), name.c_str(), H5P_DEFAULT);
  const hid_t space = H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr);
  const hid_t ds = H5Dcreate2(f.id(), name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT,
                              H5P_DEFAULT);
  ASSERT_GE(H5Dwrite(ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
  H5Dclose(ds);
  H5Sclose(space);
}

TEST_F(CheckpointTest, WeightsOfAnotherTypeAreRefusedByNameNotConverted) {
  Rewrite(path_, "actor/params/g.weight", H5T_STD_I32LE);
  ExpectLoadFails({path_, "'actor/params/g.weight'", "stored as int32", "expected float32"});
  const hid_t half = H5Tcopy(H5T_IEEE_F32LE);  // IEEE binary16
  H5Tset_fields(half, 15, 10, 5, 0, 10);
  H5Tset_size(half, 2);
  H5Tset_ebias(half, 15);
  SaveCheckpoint(path_, entries_);
  Rewrite(path_, "actor/params/g.bias", half);
  H5Tclose(half);
  ExpectLoadFails({path_, "'actor/params/g.bias'", "stored as float16"});
  SaveCheckpoint(path_, entries_);
  Rewrite(path_, "actor/params/g.bias", H5T_IEEE_F32BE);
  ExpectLoadFails({path_, "'actor/params/g.bias'", "stored as big-endian float32"});
}

TEST_F(CheckpointTest, NotAnHdf5FileIsRejected) {
  { std::ofstream(path_) << "not hdf5"; }
  ExpectLoadFails({path_, "not an HDF5 file"});
  fs::remove(path_);
  ExpectLoadFails({path_, "no such file"});
}

}  // namespace
}  // namespace apb::storage
