// Proves that a training step (actor and critic forward/backward, Adam, Polyak) allocates
// nothing on the heap once the caches exist: every malloc in this binary is counted. The second
// test does the same for the pieces of SAC, PEARL and MAML (Gaussian heads, several-view
// inputs, functional forward/backward, AdamW, clipping, SGD, flat vector ops).
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <atomic>
#include <cstdlib>
#include <functional>
#include <utility>
#include <vector>

#include "nn/adam.h"
#include "nn/apb_policy.h"
#include "nn/concat.h"
#include "nn/decision_transformer.h"
#include "nn/diag_gaussian.h"
#include "nn/dt_train_step.h"
#include "nn/flat_ops.h"
#include "nn/gaussian_kl.h"
#include "nn/grad_clip.h"
#include "nn/log_std_param.h"
#include "nn/lr_schedule.h"
#include "nn/mlp.h"
#include "nn/sgd.h"
#include "nn/tanh_gaussian.h"
#include "nn/twin_critic.h"
#include "test_util.h"

extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
}

namespace {
std::atomic<long> g_allocations{0};
}

extern "C" {
void* malloc(size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t s) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, s);
}
void* realloc(void* p, size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
void* aligned_alloc(size_t a, size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, size_t a, size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  *out = __libc_memalign(a, n);
  return *out != nullptr ? 0 : 12;
}
}

namespace apb::nn {
namespace {

using Phases = std::vector<std::pair<const char*, std::function<void()>>>;

// Warms every phase up twice (TBB's workers and pools start there), then counts each phase's
// allocations over three rounds.
void ExpectNoAllocations(const Phases& phases) {
  for (int warm = 0; warm < 2; ++warm)
    for (const auto& phase : phases) phase.second();
  const long before = g_allocations.load();
  for (int i = 0; i < 3; ++i) {
    for (const auto& [name, fn] : phases) {
      const long n = g_allocations.load();
      fn();
      EXPECT_EQ(g_allocations.load() - n, 0) << name;
    }
  }
  void* p = std::malloc(100);  // the counter works: a real allocation is seen
  EXPECT_GT(g_allocations.load() - before, 0);
  std::free(p);
}

TEST(NoAlloc, TrainingStepAllocatesNothing) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, 2);
  constexpr int kTasks = 4;
  constexpr int64_t kB = 256, kRows = kTasks * kB, kObs = 17, kAct = 6;
  ApbPolicyConfig pc;
  pc.num_tasks = kTasks;
  pc.obs_dim = kObs;
  pc.act_dim = kAct;
  TwinCriticConfig cc;
  cc.num_tasks = kTasks;
  cc.obs_dim = kObs;
  cc.act_dim = kAct;
  ApbPolicy pi(pc), pi_target(pc);
  TwinCritic q(cc), q_target(cc);
  Adam pi_adam(pi.params()), q_adam(q.params());
  Rng rng(71);
  pi.InitBackboneFanIn(rng);
  for (int k = 0; k < kTasks; ++k) {
    pi.InitAdaptersFanIn(k, rng);
    q.InitFanInUniform(k, rng);
  }
  RowMatrix obs = testing::RandomMatrix(kRows, kObs, rng);
  RowMatrix act = testing::RandomMatrix(kRows, kAct, rng);
  RowMatrix d_q = testing::RandomMatrix(kRows, 1, rng);
  RowMatrix d_act(kRows, kAct);
  ApbPolicyCache pi_cache = pi.MakeCache(kRows);
  TwinCriticCache q_cache = q.MakeCache(kRows);
  MatrixView d_act_view = View(d_act);
  // the phases of one lockstep TD3 step, each counted separately
  const std::vector<std::pair<const char*, std::function<void()>>> phases = {
      {"critic zero_grad", [&] { q.params().ZeroGrad(); }},
      {"critic forward", [&] { q.Forward(View(obs), View(act), kB, Heads::kBoth, q_cache); }},
      {"critic backward", [&] { q.Backward(View(d_q), View(d_q), kB, true, q_cache, nullptr); }},
      {"critic adam", [&] { q_adam.Step(q.params()); }},
      {"actor forward", [&] { pi.params().ZeroGrad(); pi.Forward(View(obs), kB, pi_cache); }},
      {"q1 forward",
       [&] { q.Forward(View(obs), pi.Action(pi_cache, kRows), kB, Heads::kQ1, q_cache); }},
      {"q1 backward",
       [&] { q.Backward(View(d_q), ConstMatrixView{}, kB, false, q_cache, &d_act_view); }},
      {"actor backward", [&] { pi.Backward(View(obs), View(d_act), kB, 1.0f / kTasks, pi_cache); }},
      {"actor adam", [&] { pi_adam.Step(pi.params()); }},
      {"polyak", [&] {
         PolyakUpdate(pi.params(), 0.005f, pi_target.params());
         PolyakUpdate(q.params(), 0.005f, q_target.params());
       }}};
  ExpectNoAllocations(phases);
}

TEST(NoAlloc, GaussianHeadsAndOptimisersAllocateNothing) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, 2);
  constexpr int kTasks = 4;
  constexpr int64_t kB = 256, kRows = kTasks * kB, kObs = 17, kAct = 6, kZ = 5;
  // SAC/PEARL: tanh-Gaussian actor on s, Q over [s | a | z]
  ParamSet actor_params, q_params;
  Mlp actor(actor_params, "pi", 1, {kObs, 64, 2 * kAct}, Activation::kRelu, Activation::kNone,
            actor_params.AddGroup("actor"));
  Mlp q(q_params, "q", 1, {kObs + kAct + kZ, 64, 1}, Activation::kRelu, Activation::kNone,
        q_params.AddGroup("q"));
  actor_params.Allocate();
  q_params.Allocate();
  // MAML: mean Mlp and a per-task log-std, evaluated at an outside θ'
  ParamSet pol_params;
  Mlp mean(pol_params, "mean", 1, {kObs, 64, kAct}, Activation::kTanh, Activation::kNone,
           pol_params.AddGroup("body"));
  LogStdParam log_std(pol_params, "log_std", kTasks, kAct);
  pol_params.Allocate();
  Rng rng(72);
  actor.InitFanInUniform(0, rng);
  q.InitFanInUniform(0, rng);
  mean.InitFanInUniform(0, rng);
  log_std.Init(1.0f);
  std::vector<float> theta(pol_params.values().begin(), pol_params.values().end());
  std::vector<float> theta_grads(pol_params.size(), 0.0f);
  std::vector<Rng> task_streams, row_streams;
  for (int k = 0; k < kTasks; ++k) task_streams.emplace_back(73, k);
  for (int64_t r = 0; r < kRows; ++r) row_streams.emplace_back(74, r);
  RowMatrix obs = testing::RandomMatrix(kRows, kObs, rng),
            z = testing::RandomMatrix(kRows, kZ, rng);
  RowMatrix act = testing::RandomMatrix(kRows, kAct, rng),
            adv = testing::RandomMatrix(kRows, 1, rng);
  RowMatrix saz(kRows, kObs + kAct + kZ), d_saz(kRows, kObs + kAct + kZ);
  RowMatrix d_q = RowMatrix::Constant(kRows, 1, -1.0f / kRows);
  RowMatrix d_logp = RowMatrix::Constant(kRows, 1, 0.2f / kRows);
  RowMatrix d_act(kRows, kAct), d_z = RowMatrix::Zero(kRows, kZ), d_pi(kRows, 2 * kAct);
  RowMatrix eps(kRows, kAct), x(kRows, kAct), logp(kRows, 1), kl(kRows, 1), ent(kRows, 1);
  RowMatrix d_mean(kRows, kAct), old_mean = testing::RandomMatrix(kRows, kAct, rng);
  RowMatrix old_ls = RowMatrix::Zero(1, kAct);
  MlpCache pi_cache = actor.MakeCache(kRows), q_cache = q.MakeCache(kRows);
  MlpCache mean_cache = mean.MakeCache(kRows);
  TanhGaussian head(kAct);
  TanhGaussianCache head_cache = head.MakeCache(kRows);
  MatrixView d_saz_view = View(d_saz);
  AdamConfig ac;
  ac.weight_decay = 1e-4f;
  Adam adamw(actor_params, ac);
  const Phases phases = {
      {"actor forward + tanh-Gaussian sample",
       [&] {
         actor.Forward(View(obs), kRows, pi_cache);
         head.Sample(actor.Output(pi_cache, kRows), task_streams, head_cache);
       }},
      {"concat [s|a|z] + q forward",
       [&] {
         ConcatColumns({View(obs), head.Action(head_cache, kRows), View(z)}, View(saz));
         q.Forward(View(saz), kRows, q_cache);
       }},
      {"q backward + split",
       [&] {
         q.Backward(View(saz), View(d_q), kRows, q_cache, 1.0f, false, &d_saz_view);
         SplitColumns(View(d_saz), {MatrixView{nullptr, kRows, kObs}, View(d_act),
                                    MatrixView{nullptr, kRows, kZ}});
         AddSplitColumns(View(d_saz), {MatrixView{nullptr, kRows, kObs},
                                       MatrixView{nullptr, kRows, kAct}, View(d_z)});
       }},
      {"tanh-Gaussian backward + actor backward",
       [&] {
         head.Backward(actor.Output(pi_cache, kRows), View(d_act), View(d_logp), {1e-3f, 1e-3f},
                       head_cache, View(d_pi));
         actor_params.ZeroGrad();
         actor.Backward(View(obs), View(d_pi), kRows, pi_cache, 1.0f, true, nullptr);
       }},
      {"clip + adamw + warm-up",
       [&] {
         ClipGradNorm(1.0f, actor_params);
         adamw.SetLearningRate(0, LinearWarmupLr(3e-4f, adamw.step(0), 100));
         adamw.Step(actor_params);
       }},
      {"gaussian sample + log-prob at θ'",
       [&] {
         mean.Forward(theta, View(obs), kRows, mean_cache);
         const DiagGaussian g{mean.Output(mean_cache, kRows), log_std.Values(theta)};
         SampleStandardNormal(row_streams, View(eps));
         GaussianSample(g, View(eps), View(x));
         GaussianLogProb(g, View(act), View(logp));
         GaussianEntropy(g.log_std, View(ent));
       }},
      {"gaussian backward into θ' gradients",
       [&] {
         const DiagGaussian g{mean.Output(mean_cache, kRows), log_std.Values(theta)};
         d_mean.setZero();
         GaussianLogProbBackward(g, View(act), View(adv),
                                 {View(d_mean), log_std.Grads(theta_grads)}, MatrixView{});
         GaussianEntropyBackward(g.log_std, View(adv), log_std.Grads(theta_grads));
         GaussianSampleBackward(g, View(eps), View(act),
                                {View(d_mean), log_std.Grads(theta_grads)});
         mean.Backward(theta, theta_grads, View(obs), View(d_mean), kRows, mean_cache, 1.0f, true,
                       nullptr);
       }},
      {"kl + backward",
       [&] {
         const DiagGaussian g{mean.Output(mean_cache, kRows), log_std.Values(theta)};
         const DiagGaussian old{View(old_mean), View(old_ls)};
         GaussianKl(old, g, View(kl));
         GaussianKlBackward(old, g, View(adv), {}, {View(d_mean), log_std.Grads(theta_grads)});
         GaussianKlToStandard(g, View(kl));
         GaussianKlToStandardBackward(g, View(adv), {View(d_mean), MatrixView{}});
       }},
      {"flat ops + sgd", [&] {
         const double n = Norm(theta_grads) + Dot(theta, theta_grads);
         Axpy(static_cast<float>(1e-9 * n), theta_grads, theta);
         Scale(0.5f, theta_grads);
         SgdStep(1e-3f, theta_grads, theta);
         ClipGradNorm(1.0f, theta_grads);
       }}};
  ExpectNoAllocations(phases);
}

// Meta-DT's training step (embeddings, prompt, dropout, attention, AdamW, clipping) and its
// evaluation forward, once the cache exists.
TEST(NoAlloc, DecisionTransformerStepAllocatesNothing) {
  tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, 2);
  DecisionTransformerConfig config;
  config.state_dim = 17;
  config.act_dim = 6;
  config.horizon = 5;
  config.prompt_length = 2;
  config.max_timestep = 200;
  config.transformer = {32, 2, 128, 0.1f};
  ParamSet params;
  const int group = params.AddGroup("dt");
  DecisionTransformer dt(params, "dt", config, group);
  params.Allocate();
  Rng rng(81);
  dt.Init(rng);
  constexpr int64_t kB = 8, kN = kB * 5, kP = kB * 2;
  RowMatrix rtg = testing::RandomMatrix(kN, 1, rng), s = testing::RandomMatrix(kN, 17, rng);
  RowMatrix z = testing::RandomMatrix(kN, 16, rng), a = testing::RandomMatrix(kN, 6, rng);
  RowMatrix p_rtg = testing::RandomMatrix(kP, 1, rng), p_s = testing::RandomMatrix(kP, 17, rng);
  RowMatrix p_a = testing::RandomMatrix(kP, 6, rng);
  std::vector<int32_t> t(kN, 3), p_t(kP, 1);
  std::vector<uint8_t> mask(kN, 1), p_mask(kP, 1);
  mask[0] = mask[5] = mask[6] = 0;  // left padding
  const DtSegment seg{kB, 5, View(rtg), View(s), View(z), View(a), t, mask};
  const DtSegment prompt{kB, 2, View(p_rtg), View(p_s), ConstMatrixView{}, View(p_a), p_t, p_mask};
  Adam adam(params, {1e-4f, 0.9f, 0.999f, 1e-8f, 1e-4f});
  DtCache cache = dt.MakeCache(kB);
  const DtTrainConfig train;
  const Phases phases = {
      {"dt train step",
       [&] { DtTrainStep(dt, params, group, seg, &prompt, seg.actions, train, adam, cache); }},
      {"dt eval forward without prompt", [&] { dt.Forward(seg, nullptr, false, 0, cache); }}};
  ExpectNoAllocations(phases);
}

}  // namespace
}  // namespace apb::nn
