// Replay-state samples: round trip, and a wrong shape named with the file.
#include "storage/state_sample.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/error.h"
#include "storage/hdf5.h"

namespace apb::storage {
namespace {

TEST(StateSampleTest, RoundTripIsExact) {
  StateSample s;
  s.num_tasks = 2;
  s.per_task = 3;
  s.obs_dim = 4;
  for (int i = 0; i < 24; ++i) s.states.push_back(0.5f * i - 3.0f);
  const std::string path = testing::TempDir() + "/states.h5";
  WriteStateSample(path, s);
  const StateSample back = ReadStateSample(path);
  EXPECT_EQ(back.num_tasks, 2);
  EXPECT_EQ(back.per_task, 3);
  EXPECT_EQ(back.obs_dim, 4);
  EXPECT_EQ(back.states, s.states);
  EXPECT_EQ(back.Row(1, 2)[3], s.states[23]);
}

TEST(StateSampleTest, WrongShapeIsRejectedWithTheFileName) {
  const std::string path = testing::TempDir() + "/states_2d.h5";
  {
    h5::File f = h5::File::Create(path);
    const std::vector<float> v(6, 1.0f);
    f.Write<float>("states", v, {2, 3});
  }
  try {
    ReadStateSample(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("states"), std::string::npos) << e.what();
  }
}

// A NaN state made the coverage report call everything in-distribution (issue 18, defect 6).
TEST(StateSampleTest, NonFiniteStatesAreRefusedNamingTheState) {
  const std::string path = testing::TempDir() + "/states_nan.h5";
  std::vector<float> v(2 * 3 * 4, 1.0f);
  v[(1 * 3 + 2) * 4 + 1] = std::nanf("");  // task 1, state 2
  {
    h5::File f = h5::File::Create(path);
    f.Write<float>("states", v, {2, 3, 4});  // with a valid CRC: only the value is wrong
    f.Close();
  }
  try {
    ReadStateSample(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("task 1, state 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(WriteStateSample(path, {2, 3, 4, v}), Error);
}

}  // namespace
}  // namespace apb::storage
