#include "rl/algos/meta_dt_world_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "../nn/test_util.h"
#include "meta_dt_data.h"

namespace apb::rl {
namespace {

using testing::SignTask;

struct Model {
  nn::ParamSet params;
  int group;
  MetaDtWorldModel wm;
  Model(const MetaDtWorldModelConfig& c, int64_t ds, int64_t da)
      : group(params.AddGroup("world_model")), wm(params, "wm", c, ds, da, group) {
    params.Allocate();
  }
};

MetaDtWorldModelConfig Tiny(bool decode_state) {
  MetaDtWorldModelConfig c;
  c.embed = 3;
  c.hidden = 5;
  c.context_dim = 2;
  c.context_horizon = 3;
  c.decode_state = decode_state;
  return c;
}

DtSegmentConfig SegmentsFor(const MetaDtWorldModelConfig& c) {
  DtSegmentConfig s;
  s.context_horizon = c.context_horizon;
  s.context_dim = c.context_dim;
  return s;
}

void CheckGradient(bool decode_state) {
  const MetaDtWorldModelConfig config = Tiny(decode_state);
  const storage::Dataset d = SignTask(1, 3, 4, 2, 2, 1);
  DtSegmentSampler data({&d}, SegmentsFor(config));
  Model m(config, 2, 2);
  Rng rng(2);
  nn::testing::FillNormal(m.params.values(), rng, 0.5);
  WorldModelBatch b;
  SampleWorldModelBatch(data, 6, decode_state, rng, &b);
  WorldModelCache cache = m.wm.MakeCache(6);
  auto loss = [&] {
    m.wm.Forward(b.windows, nn::View(b.s), nn::View(b.a), nn::View(b.s_next), cache);
    return m.wm.Loss(nn::View(b.target), cache);
  };
  loss();
  m.params.ZeroGrad();
  m.wm.Backward(b.windows, nn::View(b.s), nn::View(b.a), nn::View(b.s_next), cache);
  nn::testing::GradCheck opt;
  opt.max_checks = 400;
  nn::testing::ExpectGradient(m.params.values(), m.params.grads(), loss, opt, "world model");
  // the encoder receives gradient through z (GRU and every embedding)
  for (const char* name : {"wm.gru.weight_ih", "wm.emb_r.0.weight", "wm.emb_s.0.weight"}) {
    const int t = m.params.FindTensor(name);
    ASSERT_GE(t, 0) << name;
    double norm = 0;
    for (int64_t i = 0; i < m.params.tensors()[t].size; ++i) norm += std::abs(m.params.Grad(t)[i]);
    EXPECT_GT(norm, 0.0) << name;
  }
}

TEST(MetaDtWorldModel, RewardDecoderGradientMatchesFiniteDifferences) { CheckGradient(false); }
TEST(MetaDtWorldModel, StateDecoderGradientMatchesFiniteDifferences) { CheckGradient(true); }

TEST(MetaDtWorldModel, LearnsToTellTwoTasksRewardsApart) {
  MetaDtWorldModelConfig config;
  config.embed = 8;
  config.hidden = 24;
  config.context_dim = 4;
  config.batch = 64;
  config.learning_rate = 3e-3;
  const storage::Dataset plus = SignTask(1, 20, 20, 2, 1, 3), minus = SignTask(-1, 20, 20, 2, 1, 4);
  DtSegmentSampler data({&plus, &minus}, SegmentsFor(config));
  Model m(config, 2, 1);
  Rng rng(7);
  m.wm.Init(rng);
  nn::Adam adam(m.params, {.learning_rate = float(config.learning_rate)});
  WorldModelCache cache = m.wm.MakeCache(256);
  WorldModelBatch eval, b;
  SampleWorldModelBatch(data, 256, false, rng, &eval);
  auto eval_loss = [&] {
    m.wm.Forward(eval.windows, nn::View(eval.s), nn::View(eval.a), nn::View(eval.s_next), cache);
    return m.wm.Loss(nn::View(eval.target), cache);
  };
  const double first = eval_loss();
  for (int step = 0; step < 1500; ++step) {
    SampleWorldModelBatch(data, config.batch, false, rng, &b);
    WorldModelStep(m.wm, m.params, b, adam, cache);
  }
  const double last = eval_loss();
  // without the context the best prediction is 0 (loss E[a^2] = 1/3); with it, sign * a
  EXPECT_LT(last, 0.06) << "first " << first;
  // z separates the tasks: the task means lie further apart than the spread within a task
  AttachContexts(m.wm, cache, data);
  DtBatch seg;
  seg.Resize(2, 20, 2, config.context_dim, 1);
  data.FillSegment(0, 20, 0, &seg);  // episode 1 of each task
  data.FillSegment(1, 20, 1, &seg);
  std::vector<double> mean[2];
  for (int k = 0; k < 2; ++k) {
    mean[k].assign(config.context_dim, 0.0);
    for (int t = config.context_horizon; t < 20; ++t)
      for (int c = 0; c < config.context_dim; ++c) mean[k][c] += seg.contexts(k * 20 + t, c) / 16;
  }
  double between = 0, within = 0;
  for (int c = 0; c < config.context_dim; ++c) between += std::pow(mean[0][c] - mean[1][c], 2);
  for (int k = 0; k < 2; ++k)
    for (int t = config.context_horizon; t < 20; ++t)
      for (int c = 0; c < config.context_dim; ++c)
        within += std::pow(seg.contexts(k * 20 + t, c) - mean[k][c], 2) / 32;
  EXPECT_GT(between, 4 * within) << "between " << between << " within " << within;
}

}  // namespace
}  // namespace apb::rl
