// The shared evaluation protocol: side-by-side episodes against a hand-run batch, consecutive
// episodes with the context carried (and reset between evaluations), sampled actions from the
// evaluator's own streams, the same numbers on 1 and 2 threads.
#include "rl/evaluation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace apb::rl {
namespace {

// Pushes towards +x in an environment's first episode of an evaluation and towards -x after:
// a policy whose behaviour depends on the context it carried over.
class SwitchingPolicy final : public EvalPolicy {
 public:
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override {
    for (int64_t e = 0; e < actions.rows; ++e) {
      const float push = episodes_seen_[e] == 0 ? 1.0f : -1.0f;
      for (int64_t j = 0; j < actions.cols; ++j) {
        float a = j == 0 ? push : 0.0f;
        if (mode == ActionMode::kSampled) a += static_cast<float>(rngs[e].Uniform(-0.5, 0.5));
        actions.Row(e)[j] = a;
      }
    }
  }
  void ResetContext(int num_envs) override {
    ++resets_;
    episodes_seen_.assign(num_envs, 0);
  }
  void ObserveContext(const StepRows& step) override {
    for (int e = 0; e < step.num_envs; ++e)
      episodes_seen_[e] += step.terminated[e] || step.truncated[e];
  }
  int resets_ = 0;
  std::vector<int> episodes_seen_;
};

const std::vector<double> kParams = {0.0, std::numbers::pi};  // goals at +x and -x

TEST(EvaluationTest, SideBySideEpisodesMatchAHandRunBatch) {
  const EvalProtocol protocol{.episodes = 3};
  Evaluator ev("point-reach", kParams, protocol, 11, 1);
  SwitchingPolicy policy;
  const EvalPoint point = ev.Run(policy, 40);
  EXPECT_EQ(point.step, 40);
  EXPECT_EQ(policy.resets_, 1);
  // the same environments stepped by hand: every episode is a first one (push +x)
  sim::BatchSim sim({.family = "point-reach", .params = {0, 0, 0, kParams[1], kParams[1], kParams[1]},
                     .seed = 11});
  sim.Reset();  // as every evaluation starts
  std::vector<float> push(6 * sim.act_dim(), 0.0f);
  for (int e = 0; e < 6; ++e) push[e * sim.act_dim()] = 1.0f;
  std::vector<double> returns(6);
  for (int t = 0; t < sim.horizon(); ++t) sim.Step(push, 6, sim.act_dim());
  for (int e = 0; e < 6; ++e) returns[e] = sim.episode_return()[e];
  for (int k = 0; k < 2; ++k) {
    double mean = 0.0;
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(ev.episode_returns()[k * 3 + j], returns[k * 3 + j]);
      mean += returns[k * 3 + j] / 3;
    }
    EXPECT_EQ(point.returns[k], mean);
  }
  EXPECT_GT(point.returns[0], point.returns[1]);  // pushing towards the goal pays
}

TEST(EvaluationTest, ConsecutiveEpisodesCarryTheContextAndResetItPerEvaluation) {
  Evaluator ev("point-reach", kParams, {.episodes = 3, .carry_context = true}, 11, 1);
  SwitchingPolicy policy;
  ev.Run(policy, 0);
  const std::vector<double> r = ev.episode_returns();
  ASSERT_EQ(r.size(), 6u);
  // learner 0's goal is at +x: its first episode (push +x) beats the later ones (push -x);
  // learner 1's goal is at -x: the reverse
  EXPECT_GT(r[0], r[1]);
  EXPECT_GT(r[0], r[2]);
  EXPECT_LT(r[3], r[4]);
  EXPECT_LT(r[3], r[5]);
  ev.Run(policy, 1);
  EXPECT_EQ(policy.resets_, 2);
  EXPECT_GT(ev.episode_returns()[0], ev.episode_returns()[1]);  // a fresh context again
}

// A horizon of its own cuts every episode there: the returns of the first 20 steps.
TEST(EvaluationTest, AShorterHorizonCutsTheEpisodes) {
  Evaluator full("point-reach", kParams, {.episodes = 2}, 11, 1);
  Evaluator cut("point-reach", kParams, {.episodes = 2, .horizon = 20}, 11, 1);
  SwitchingPolicy policy;
  full.Run(policy, 0);
  cut.Run(policy, 0);
  for (int i = 0; i < 4; ++i) {
    EXPECT_GT(cut.episode_returns()[i], full.episode_returns()[i]) << i;  // rewards are < 0
    EXPECT_LT(cut.episode_returns()[i], 0.0) << i;
  }
  // by hand: the same environments, 20 steps
  sim::BatchSim sim({.family = "point-reach", .params = {0, 0, kParams[1], kParams[1]}, .seed = 11});
  sim.Reset();
  std::vector<float> push(4 * sim.act_dim(), 0.0f);
  for (int e = 0; e < 4; ++e) push[e * sim.act_dim()] = 1.0f;
  for (int t = 0; t < 20; ++t) sim.Step(push, 4, sim.act_dim());
  for (int e = 0; e < 4; ++e) EXPECT_EQ(cut.episode_returns()[e], sim.current_return()[e]);
  EXPECT_THROW(Evaluator("point-reach", kParams, {.episodes = 1, .horizon = 51}, 1, 1), Error);
  EXPECT_THROW(
      Evaluator("point-reach", kParams, {.episodes = 1, .carry_context = true, .horizon = 9}, 1, 1),
      Error);
}

TEST(EvaluationTest, SampledActionsAreTheSameOnAnyThreadCount) {
  auto run = [](int threads, ActionMode mode) {
    Evaluator ev("point-reach", kParams, {.episodes = 2, .mode = mode}, 5, threads);
    SwitchingPolicy policy;
    ev.Run(policy, 0);
    return ev.episode_returns();
  };
  EXPECT_EQ(run(1, ActionMode::kSampled), run(2, ActionMode::kSampled));
  EXPECT_NE(run(1, ActionMode::kSampled), run(1, ActionMode::kDeterministic));
}

}  // namespace
}  // namespace apb::rl
