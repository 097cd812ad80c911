#include "nn/lr_schedule.h"

#include <gtest/gtest.h>

#include "common/error.h"

namespace apb::nn {
namespace {

TEST(LrSchedule, LinearWarmupAsMetaDtLambda) {
  EXPECT_FLOAT_EQ(LinearWarmupLr(1e-3f, 0, 4), 0.25e-3f);  // the first step already moves
  EXPECT_FLOAT_EQ(LinearWarmupLr(1e-3f, 2, 4), 0.75e-3f);
  EXPECT_FLOAT_EQ(LinearWarmupLr(1e-3f, 3, 4), 1e-3f);
  EXPECT_FLOAT_EQ(LinearWarmupLr(1e-3f, 1000, 4), 1e-3f);
  EXPECT_FLOAT_EQ(LinearWarmupLr(1e-3f, 0, 0), 1e-3f);
  EXPECT_THROW(LinearWarmupLr(1e-3f, 0, -1), Error);
  EXPECT_THROW(LinearWarmupLr(1e-3f, -1, 4), Error);
}

TEST(LrSchedule, LinearDecayToZero) {
  EXPECT_FLOAT_EQ(LinearDecayLr(2.0f, 0, 8), 2.0f);
  EXPECT_FLOAT_EQ(LinearDecayLr(2.0f, 6, 8), 0.5f);
  EXPECT_EQ(LinearDecayLr(2.0f, 8, 8), 0.0f);
  EXPECT_EQ(LinearDecayLr(2.0f, 9, 8), 0.0f);
  EXPECT_THROW(LinearDecayLr(2.0f, 0, 0), Error);
}

}  // namespace
}  // namespace apb::nn
