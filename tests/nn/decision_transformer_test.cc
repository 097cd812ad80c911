#include "nn/decision_transformer.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <vector>

#include "nn/dt_train_step.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

DecisionTransformerConfig TinyConfig() {
  DecisionTransformerConfig c;
  c.state_dim = 3;
  c.act_dim = 2;
  c.context_dim = 2;
  c.horizon = 4;
  c.prompt_length = 2;
  c.max_timestep = 12;
  c.transformer = {8, 2, 16, 0.2f};
  return c;
}

// Owning storage for one segment (or prompt) of `batch` sequences of `steps` steps, each
// sequence left-padded to `valid[b]` real steps.
struct Segment {
  RowMatrix rtg, states, contexts, actions;
  std::vector<int32_t> timesteps;
  std::vector<uint8_t> mask;
  DtSegment view;
  Segment(const DecisionTransformerConfig& c, int64_t batch, int64_t steps,
          const std::vector<int>& valid, Rng& rng) {
    const int64_t n = batch * steps;
    rtg = RandomMatrix(n, 1, rng);
    states = RandomMatrix(n, c.state_dim, rng);
    contexts = RandomMatrix(n, c.context_dim, rng);
    actions = RandomMatrix(n, c.act_dim, rng, 0.5);
    for (int64_t b = 0; b < batch; ++b)
      for (int64_t t = 0; t < steps; ++t) {
        const bool real = t >= steps - valid[b];
        timesteps.push_back(real ? int32_t(rng.Below(uint64_t(c.max_timestep))) : 0);
        mask.push_back(real ? 1 : 0);
      }
    view = {batch, steps, View(rtg), View(states), View(contexts), View(actions), timesteps, mask};
  }
};

struct Model {
  ParamSet params;
  int group;
  DecisionTransformer dt;
  Model(const DecisionTransformerConfig& c)
      : group(params.AddGroup("dt")), dt(params, "dt", c, group) {
    params.Allocate();
  }
};

TEST(DecisionTransformer, LossGradientMatchesFiniteDifferences) {
  const DecisionTransformerConfig config = TinyConfig();
  Model m(config);
  Rng rng(1);
  testing::FillNormal(m.params.values(), rng, 0.4);
  Segment seg(config, 2, 4, {4, 3}, rng), prompt(config, 2, 2, {2, 1}, rng);
  const RowMatrix target = RandomMatrix(8, config.act_dim, rng, 0.5);
  DtCache cache = m.dt.MakeCache(3);
  auto loss = [&] {
    m.dt.Forward(seg.view, &prompt.view, true, 5, cache);
    return m.dt.ActionLoss(seg.view, View(target), cache);
  };
  loss();
  m.dt.Backward(seg.view, &prompt.view, cache);
  testing::GradCheck opt;
  opt.max_checks = 700;
  opt.atol = 1e-3;
  testing::ExpectGradient(m.params.values(), m.params.grads(), loss, opt, "params");
  // every part of the model receives gradient: the prompt's and the state encoder's layers too
  for (const char* name : {"dt.prompt_embed_state.weight", "dt.state_encoder.weight",
                           "dt.prompt_embed_timestep.weight", "dt.embed_timestep.weight"}) {
    const int t = m.params.FindTensor(name);
    ASSERT_GE(t, 0) << name;
    double norm = 0;
    for (int64_t i = 0; i < m.params.tensors()[t].size; ++i)
      norm += std::abs(m.params.Grad(t)[i]);
    EXPECT_GT(norm, 0.0) << name;
  }
}

// Padded steps are invisible: changing their inputs changes neither predictions nor loss.
TEST(DecisionTransformer, PaddedStepsChangeNothing) {
  const DecisionTransformerConfig config = TinyConfig();
  Model m(config);
  Rng rng(2);
  m.dt.Init(rng);
  Segment seg(config, 2, 4, {4, 2}, rng), prompt(config, 2, 2, {1, 2}, rng);
  DtCache cache = m.dt.MakeCache(2);
  m.dt.Forward(seg.view, &prompt.view, false, 0, cache);
  const double base_loss = m.dt.ActionLoss(seg.view, seg.view.actions, cache);
  std::vector<float> base(cache.pred.data(), cache.pred.data() + 8 * config.act_dim);
  // sequence 1: steps 0, 1 padded (rows 4, 5); sequence 0's prompt: step 0 (row 0)
  seg.states.row(4).array() += 3.0f;
  seg.rtg(5, 0) = 9.0f;
  seg.timesteps[4] = 11;
  prompt.actions.row(0).array() -= 2.0f;
  prompt.timesteps[0] = 7;
  m.dt.Forward(seg.view, &prompt.view, false, 0, cache);
  for (int64_t r = 0; r < 8; ++r) {
    if (r == 4 || r == 5) continue;  // predictions at padded steps are don't-cares
    for (int64_t j = 0; j < config.act_dim; ++j)
      EXPECT_EQ(cache.pred(r, j), base[r * config.act_dim + j]) << r;
  }
  EXPECT_EQ(m.dt.ActionLoss(seg.view, seg.view.actions, cache), base_loss);
  // while a real prompt step (sequence 1's first) does change them
  prompt.actions.row(2).array() -= 2.0f;
  m.dt.Forward(seg.view, &prompt.view, false, 0, cache);
  EXPECT_NE(cache.pred(6, 0), base[6 * config.act_dim]);
}

// A tiny model learns a small synthetic task: the action is a function of the state and of
// the task context z, so it must use both token paths.
TEST(DecisionTransformer, TinyModelFitsSyntheticSequences) {
  DecisionTransformerConfig config = TinyConfig();
  config.prompt_length = 0;
  config.transformer = {16, 1, 64, 0.0f};
  Model m(config);
  Rng rng(3);
  m.dt.Init(rng);
  const int64_t batch = 16, steps = 4;
  Segment seg(config, batch, steps, std::vector<int>(batch, steps), rng);
  for (int64_t b = 0; b < batch; ++b) {
    const float z = b % 2 == 0 ? 1.0f : -1.0f;  // two tasks
    for (int64_t t = 0; t < steps; ++t) {
      const int64_t r = b * steps + t;
      seg.contexts.row(r).setConstant(z);
      seg.actions(r, 0) = 0.8f * std::tanh(seg.states(r, 0) + z);
      seg.actions(r, 1) = 0.5f * std::tanh(seg.states(r, 1) - seg.states(r, 2));
    }
  }
  const RowMatrix target = seg.actions;
  seg.actions.setZero();  // the current action is never an input of its own prediction
  Adam adam(m.params, {1e-3f, 0.9f, 0.999f, 1e-8f, 1e-4f});
  DtTrainConfig train;
  train.learning_rate = 3e-3f;
  train.warmup_steps = 20;
  train.grad_clip = 1.0f;
  DtCache cache = m.dt.MakeCache(batch);
  double first = 0, last = 0;
  for (int step = 0; step < 300; ++step) {
    const DtStepStats s = DtTrainStep(m.dt, m.params, m.group, seg.view, nullptr, View(target),
                                      train, adam, cache);
    if (step == 0) first = s.loss;
    last = s.loss;
  }
  // ignoring z leaves about a twentieth of the first loss; using it, far less
  EXPECT_LT(last, first / 100) << "first " << first << " last " << last;
}

TEST(DecisionTransformer, TrainingStepsBitIdenticalOnOneAndTwoThreads) {
  DecisionTransformerConfig config = TinyConfig();
  config.transformer = {32, 2, 128, 0.1f};
  std::vector<float> result[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    Model m(config);
    Rng rng(4);
    m.dt.Init(rng);
    std::vector<int> valid;
    for (int b = 0; b < 24; ++b) valid.push_back(1 + b % 4);
    Segment seg(config, 24, 4, valid, rng), prompt(config, 24, 2, std::vector<int>(24, 2), rng);
    Adam adam(m.params, {1e-3f, 0.9f, 0.999f, 1e-8f, 1e-4f});
    DtTrainConfig train;
    train.warmup_steps = 2;
    DtCache cache = m.dt.MakeCache(24);
    for (int step = 0; step < 3; ++step)
      DtTrainStep(m.dt, m.params, m.group, seg.view, &prompt.view, seg.view.actions, train, adam,
                  cache);
    result[threads - 1].assign(m.params.values().begin(), m.params.values().end());
  }
  EXPECT_TRUE(testing::BitEqual(result[0], result[1]));
}

TEST(DecisionTransformer, BadInputsNameTheProblem) {
  DecisionTransformerConfig config = TinyConfig();
  config.prompt_length = 0;
  Model m(config);
  Rng rng(5);
  Segment seg(config, 2, 4, {4, 4}, rng), prompt(config, 2, 2, {2, 2}, rng);
  DtCache cache = m.dt.MakeCache(2);
  auto message = [&](auto&& fn) {
    try {
      fn();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { m.dt.Forward(seg.view, &prompt.view, false, 0, cache); })
                .find("prompt_length 0"),
            std::string::npos);
  DtSegment wrong = seg.view;
  wrong.states = {seg.states.data(), 8, 2};
  EXPECT_NE(message([&] { m.dt.Forward(wrong, nullptr, false, 0, cache); })
                .find("segment states"),
            std::string::npos);
  config.horizon = 0;
  ParamSet p;
  EXPECT_NE(message([&] { DecisionTransformer(p, "x", config, p.AddGroup("g")); }).find("horizon"),
            std::string::npos);
  seg.timesteps[0] = 99;
  EXPECT_NE(message([&] { m.dt.Forward(seg.view, nullptr, false, 0, cache); }).find("index 99"),
            std::string::npos);
}

}  // namespace
}  // namespace apb::nn
