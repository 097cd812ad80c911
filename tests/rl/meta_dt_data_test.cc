// Meta-DT's stage 0 rules (rl/algos/meta_dt_data.h) against hand computation: the medium
// checkpoint nearest halfway from the first to the final return (negative returns, ties, a
// task that got worse), the environments per collection round, and the SAC stage's loop.
#include "rl/algos/meta_dt_data.h"

#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"

namespace apb::rl {
namespace {

int Medium(const std::vector<double>& returns) { return ChooseMediumCheckpoint(returns).index; }

TEST(MetaDtDataTest, MediumIsTheCheckpointNearestHalfwayFromFirstToFinal) {
  EXPECT_EQ(Medium({-100, -80, -60, -40, -20}), 2);  // target -60 (cheetah-vel's sign)
  EXPECT_EQ(ChooseMediumCheckpoint(std::vector<double>{-100, -20}).target, -60.0);
  EXPECT_EQ(Medium({0, 100, 400, 900, 1000}), 2);    // target 500: 400 is 100 off, 900 is 400
  EXPECT_EQ(Medium({0, 4, 6, 10}), 1);               // target 5: a tie goes to the earlier
  EXPECT_EQ(Medium({10, 5, 0}), 1);                  // a task that got worse: still halfway
  EXPECT_EQ(Medium({3}), 0);
  EXPECT_THROW(Medium({}), Error);
}

TEST(MetaDtDataTest, CollectRoundsAreWhole) {
  EXPECT_EQ(CollectEnvsFor(100), 25);
  EXPECT_EQ(CollectEnvsFor(30), 15);
  EXPECT_EQ(CollectEnvsFor(6), 6);
  EXPECT_EQ(CollectEnvsFor(97), 1);
}

TEST(MetaDtDataTest, SacStageEvaluatesAtEveryCheckpointAndNeverTerminates) {
  MetaDtDataConfig c;
  c.checkpoint_every = 4000;
  c.start_steps = 10000;
  c.seed = 412;
  const SacRunConfig s = MetaDtSacConfig(c, {0.5, 1.5}, 100000, 2);
  EXPECT_EQ(s.loop.eval_every, 4000);
  EXPECT_TRUE(s.loop.never_terminate);
  EXPECT_EQ(s.loop.params, (std::vector<double>{0.5, 1.5}));
  EXPECT_EQ(s.loop.steps, 100000);
  EXPECT_EQ(s.loop.start_steps, 10000);
  EXPECT_EQ(s.loop.seed, 412u);
  EXPECT_EQ(s.loop.num_threads, 2);
}

}  // namespace
}  // namespace apb::rl
