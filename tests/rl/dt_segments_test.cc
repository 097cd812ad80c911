#include "rl/dt_segments.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "../nn/test_util.h"

namespace apb::rl {
namespace {

// A hand-made dataset: episodes of the given lengths, obs_dim 1, act_dim 1. Transition t of
// episode e has observation and action e * 100 + t and reward 1 + t (so the return to go of
// step t of an episode of length L is sum_{u=t}^{L-1} (1 + u)).
storage::Dataset HandMade(const std::vector<int>& lengths, double param = 0.5) {
  storage::Dataset d;
  d.info.task_family = "point-reach";
  d.info.task_param = param;
  d.info.obs_dim = 1;
  d.info.act_dim = 1;
  for (size_t e = 0; e < lengths.size(); ++e) {
    d.episode_starts.push_back(d.size());
    for (int t = 0; t < lengths[e]; ++t) {
      const float v = static_cast<float>(e * 100 + t);
      d.observations.push_back(v);
      d.next_observations.push_back(v + 1);
      d.actions.push_back(v);
      d.rewards.push_back(1.0f + t);
      d.terminals.push_back(0);
      d.timeouts.push_back(t + 1 == lengths[e]);
    }
  }
  return d;
}

DtSegmentConfig Small() {
  DtSegmentConfig c;
  c.horizon = 4;
  c.prompt_length = 2;
  c.context_horizon = 2;
  c.max_timestep = 3;
  c.return_scale = 10.0;
  c.context_dim = 1;
  return c;
}

double Rtg(int t, int length) {
  double s = 0;
  for (int u = t; u < length; ++u) s += 1 + u;
  return s;
}

TEST(DtSegments, SegmentAtAnEpisodeEndIsLeftPaddedWithTheRightValues) {
  const storage::Dataset d = HandMade({3, 5});
  DtSegmentSampler sampler({&d}, Small());
  EXPECT_EQ(sampler.num_episodes(0), 2);
  EXPECT_DOUBLE_EQ(sampler.ReturnMin(0), Rtg(0, 3));
  EXPECT_DOUBLE_EQ(sampler.ReturnMax(0), Rtg(0, 5));
  DtBatch b;
  b.Resize(2, 4, 1, 1, 1);
  sampler.FillSegment(0, 1, 0, &b);  // episode 0, steps 1 and 2 only
  sampler.FillSegment(0, 3, 1, &b);  // episode 1, steps 0..3
  const std::vector<uint8_t> mask = {0, 0, 1, 1, 1, 1, 1, 1};
  EXPECT_EQ(b.mask, mask);
  const std::vector<float> actions = {0, 0, 1, 2, 100, 101, 102, 103};
  const std::vector<int32_t> timesteps = {0, 0, 1, 2, 0, 1, 2, 2};  // capped at 3 - 1
  EXPECT_EQ(b.timesteps, timesteps);
  for (int r = 0; r < 8; ++r) EXPECT_EQ(b.actions(r, 0), actions[r]) << r;
  EXPECT_FLOAT_EQ(b.returns_to_go(2, 0), Rtg(1, 3) / 10);
  EXPECT_FLOAT_EQ(b.returns_to_go(3, 0), Rtg(2, 3) / 10);
  EXPECT_FLOAT_EQ(b.returns_to_go(7, 0), Rtg(3, 5) / 10);
  EXPECT_EQ(b.returns_to_go(0, 0), 0.0f);
  // states normalised over all 8 observations
  double mean = 0, sq = 0;
  for (float x : d.observations) mean += x / 8.0;
  for (float x : d.observations) sq += (x - mean) * (x - mean) / 8.0;
  EXPECT_NEAR(b.states(4, 0), (100 - mean) / (std::sqrt(sq) + 1e-6), 1e-5);
  EXPECT_EQ(b.states(0, 0), 0.0f);
  EXPECT_EQ(b.task[1], 0);
}

TEST(DtSegments, SampledSegmentsNeverCrossAnEpisodeBoundary) {
  const storage::Dataset a = HandMade({3, 5, 1, 6}), c = HandMade({2, 7}, 0.7);
  DtSegmentSampler sampler({&a, &c}, Small());
  Rng rng(5);
  DtBatch b;
  int short_ones = 0;
  std::vector<int> tasks(2, 0);
  for (int rep = 0; rep < 50; ++rep) {
    sampler.SampleSegments(16, rng, &b);
    for (int64_t s = 0; s < b.batch; ++s) {
      ++tasks[b.task[s]];
      int prev = -1;
      for (int64_t t = 0; t < b.steps; ++t) {
        const int64_t r = s * b.steps + t;
        if (!b.mask[r]) {
          ASSERT_EQ(prev, -1) << "padding after a real step";
          continue;
        }
        const int v = static_cast<int>(b.actions(r, 0));
        if (prev >= 0) {
          ASSERT_EQ(v, prev + 1) << "steps of one episode, in order";
        }
        prev = v;
      }
      ASSERT_GE(prev, 0);
      short_ones += b.mask[s * b.steps] == 0;
    }
  }
  EXPECT_GT(short_ones, 0);
  EXPECT_GT(tasks[0], 0);
  EXPECT_GT(tasks[1], 0);
}

TEST(DtSegments, SameSeedSameSegmentsAndPrompts) {
  const storage::Dataset a = HandMade({3, 5, 6}), c = HandMade({4, 7}, 0.7);
  std::vector<float> got[2];
  for (int k = 0; k < 2; ++k) {
    DtSegmentSampler sampler({&a, &c}, Small());
    Rng rng(9);
    DtBatch seg, prompt;
    sampler.SampleSegments(32, rng, &seg);
    sampler.SamplePrompts(seg, rng, &prompt);
    for (const nn::RowMatrix* m : {&seg.actions, &seg.returns_to_go, &prompt.actions})
      got[k].insert(got[k].end(), m->data(), m->data() + m->size());
    for (int32_t t : seg.timesteps) got[k].push_back(float(t));
  }
  EXPECT_TRUE(nn::testing::BitEqual(got[0], got[1]));
}

TEST(DtSegments, WindowsHoldThePreviousTransitionsOfTheEpisodeOnly) {
  const storage::Dataset d = HandMade({3, 5});
  DtSegmentSampler sampler({&d}, Small());  // h = 2
  ContextWindows w;
  const std::vector<int64_t> rows = {3, 4, 6};  // episode 1 steps 0, 1, 3
  sampler.Windows(0, rows, &w);
  // step j of window i is row j * 3 + i
  EXPECT_EQ(w.actions(0, 0), 0.0f);  // step 0 of the episode: nothing before it
  EXPECT_EQ(w.actions(3, 0), 0.0f);
  EXPECT_EQ(w.actions(1, 0), 0.0f);  // step 1: only step 0 (row 3), in the last slot
  EXPECT_EQ(w.actions(4, 0), 100.0f);
  EXPECT_EQ(w.rewards(4, 0), 1.0f);
  EXPECT_EQ(w.actions(2, 0), 101.0f);  // step 3: steps 1 and 2
  EXPECT_EQ(w.actions(5, 0), 102.0f);
  EXPECT_EQ(w.states(5, 0), 102.0f);  // windows are raw, not normalised
}

TEST(DtSegments, PromptsComeFromTopEpisodesWeightedByError) {
  // returns grow with length: the top 3 episodes are those of lengths 9, 8, 7
  const storage::Dataset d = HandMade({2, 9, 3, 8, 7});
  DtSegmentSampler sampler({&d}, Small());  // k = 2, h = 2
  Rng rng(3);
  DtBatch seg, prompt;
  seg.Resize(64, 4, 1, 1, 1);  // every sequence of task 0
  sampler.SamplePrompts(seg, rng, &prompt);
  for (int64_t s = 0; s < 64; ++s) {
    const int e = static_cast<int>(prompt.actions(s * 2, 0)) / 100;
    EXPECT_TRUE(e == 1 || e == 3 || e == 4) << e;
    const int t = static_cast<int>(prompt.actions(s * 2, 0)) % 100;
    EXPECT_GE(t, 2);  // starts in [h, length - k]
    EXPECT_EQ(prompt.mask[s * 2 + 1], 1);
  }
  // all the error on steps 5 and 6 of each episode: the only start of nonzero weight is 5
  std::vector<float> errors(d.size(), 0.0f);
  for (int64_t e = 0; e < sampler.num_episodes(0); ++e)
    for (int64_t r = sampler.EpisodeBegin(0, e); r < sampler.EpisodeEnd(0, e); ++r) {
      const int64_t t = r - sampler.EpisodeBegin(0, e);
      if (t == 5 || t == 6) errors[r] = 1.0f;
    }
  sampler.SetPromptErrors(0, errors);
  sampler.SamplePrompts(seg, rng, &prompt);
  for (int64_t s = 0; s < 64; ++s) {
    const int t = static_cast<int>(prompt.actions(s * 2, 0)) % 100;
    EXPECT_TRUE(t == 4 || t == 5 || t == 6) << t;  // windows [4,6), [5,7), [6,8) touch them
  }
}

TEST(DtSegments, BadDatasetsAreRefusedNamingTheTask) {
  const storage::Dataset a = HandMade({3});
  storage::Dataset wide = HandMade({3});
  wide.info.obs_dim = 2;
  try {
    DtSegmentSampler sampler({&a, &wide}, Small());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("task 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace apb::rl
