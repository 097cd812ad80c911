#include "rl/algos/meta_dt.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "../nn/test_util.h"
#include "meta_dt_data.h"

namespace apb::rl {
namespace {

// Two-dimensional states and actions, actions in [-0.9, 0.9].
storage::Dataset Task(float sign, int episodes, int length, uint64_t seed) {
  return testing::SignTask(sign, episodes, length, 2, 2, seed, 0.9);
}

MetaDtWorldModelConfig TinyWorldModel() {
  MetaDtWorldModelConfig c;
  c.embed = 4;
  c.hidden = 8;
  c.context_dim = 3;
  c.context_horizon = 2;
  c.batch = 16;
  return c;
}

MetaDtTransformerConfig TinyTransformer() {
  MetaDtTransformerConfig c;
  c.horizon = 4;
  c.prompt_length = 2;
  c.dim = 16;
  c.layers = 1;
  c.mlp_dim = 32;
  c.dropout = 0.1;
  c.batch = 8;
  c.learning_rate = 1e-3;
  c.warmup_steps = 2;
  c.warm_train = 2;
  c.return_scale = 10;
  return c;
}

// Two tasks with their z from a (randomly initialised) frozen world model.
struct Data {
  storage::Dataset plus = Task(1, 4, 10, 1), minus = Task(-1, 4, 10, 2);
  DtSegmentSampler sampler;
  explicit Data(const MetaDtTransformerConfig& dt)
      : sampler({&plus, &minus}, SegmentConfig(TinyWorldModel(), dt, 10)) {
    nn::ParamSet params;
    MetaDtWorldModel wm(params, "world_model", TinyWorldModel(), 2, 2, params.AddGroup("wm"));
    params.Allocate();
    Rng rng(11);
    wm.Init(rng);
    WorldModelCache cache = wm.MakeCache(7);  // chunks of 7 rows
    AttachContexts(wm, cache, sampler);
  }
};

TEST(MetaDt, SegmentsCarryTheFrozenWorldModelsZ) {
  const MetaDtTransformerConfig dt = TinyTransformer();
  Data data(dt);
  // the z of row 13 of task 1 is the encoder's output on that row's window
  nn::ParamSet params;
  MetaDtWorldModel wm(params, "world_model", TinyWorldModel(), 2, 2, params.AddGroup("wm"));
  params.Allocate();
  Rng rng(11);
  wm.Init(rng);
  WorldModelBatch b;
  const int64_t row = 13;
  TaskWorldModelBatch(data.sampler, 1, std::span<const int64_t>(&row, 1), false, &b);
  WorldModelCache cache = wm.MakeCache(1);
  wm.Encode(b.windows, 1, cache);
  DtBatch seg;
  seg.Resize(1, dt.horizon, 2, 3, 2);
  data.sampler.FillSegment(1, row, 0, &seg);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(seg.contexts(0, c), wm.Z(cache).Row(0)[c]) << c;
  EXPECT_NE(seg.contexts(0, 0), 0.0f);
}

TEST(MetaDt, ATrainingStepWithZAndPromptLowersTheLossOnItsBatch) {
  MetaDtTransformerConfig dt = TinyTransformer();
  dt.dropout = 0;
  dt.warmup_steps = 0;
  Data data(dt);
  MetaDtLearner learner(dt, data.sampler, 3);
  Rng rng(4);
  DtBatch seg, prompt;
  data.sampler.SampleSegments(dt.batch, rng, &seg);
  data.sampler.SamplePrompts(seg, rng, &prompt);
  const nn::DtSegment s = seg.View(), p = prompt.View();
  nn::DtCache cache = learner.model().MakeCache(dt.batch);
  auto loss = [&] {
    learner.model().Forward(s, &p, false, 0, cache);
    return learner.model().ActionLoss(s, s.actions, cache);
  };
  const double before = loss();
  nn::Adam adam(learner.params(), {.learning_rate = 1e-3f, .weight_decay = 1e-4f});
  const nn::DtTrainConfig train{.learning_rate = 1e-3f, .warmup_steps = 0};
  const nn::DtStepStats st =
      nn::DtTrainStep(learner.model(), learner.params(), 0, s, &p, s.actions, train, adam, cache);
  EXPECT_DOUBLE_EQ(st.loss, before);  // no dropout: the step's loss is the same forward's
  const double after = loss();
  EXPECT_LT(after, before);
}

TEST(MetaDt, UpdatesBitIdenticalOnOneAndTwoThreadsAcrossTheWarmTrainSwitch) {
  const MetaDtTransformerConfig dt = TinyTransformer();
  std::vector<float> params[2];
  std::vector<double> losses[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    Data data(dt);
    MetaDtLearner learner(dt, data.sampler, 5);
    for (int u = 0; u < 5; ++u) losses[threads - 1].push_back(learner.Update());
    params[threads - 1].assign(learner.params().values().begin(),
                               learner.params().values().end());
  }
  EXPECT_TRUE(nn::testing::BitEqual(params[0], params[1]));
  EXPECT_EQ(losses[0], losses[1]);
  for (double l : losses[0]) EXPECT_TRUE(std::isfinite(l));
}

TEST(MetaDt, WorldModelLearnerUpdatesAreReproducible) {
  const MetaDtTransformerConfig dt = TinyTransformer();
  std::vector<double> losses[2];
  for (int k = 0; k < 2; ++k) {
    Data data(dt);
    WorldModelLearner learner(TinyWorldModel(), data.sampler, 9);
    for (int u = 0; u < 20; ++u) losses[k].push_back(learner.Update());
  }
  EXPECT_EQ(losses[0], losses[1]);
}

TEST(MetaDt, TheTransformerRefusesDataWithoutZ) {
  const storage::Dataset plus = Task(1, 2, 10, 1);
  const MetaDtTransformerConfig dt = TinyTransformer();
  DtSegmentSampler bare({&plus}, SegmentConfig(TinyWorldModel(), dt, 10));
  try {
    MetaDtLearner learner(dt, bare, 1);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no z"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace apb::rl
