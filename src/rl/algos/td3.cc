#include "rl/algos/td3.h"

#include <algorithm>
#include <cmath>

#include <oneapi/tbb/parallel_for.h>

#include "common/error.h"
#include "common/lap_timer.h"
#include "dist/communicator.h"
#include "rl/adapter_reset.h"

namespace apb::rl {
namespace {

// Rows per job of the actor step's row-parallel part (see ActorStep).
constexpr int64_t kActorPanelRows = 128;

// Random streams of a learner, one per (purpose, task), all derived from the run's seed.
enum Stream : uint64_t { kInit = 1, kSample = 2, kTargetNoise = 3 };
Rng TaskStream(uint64_t seed, Stream purpose, int task) {
  return Rng(seed, (static_cast<uint64_t>(purpose) << 32) | static_cast<uint64_t>(task));
}

nn::ApbPolicyConfig ActorConfig(const Td3Config& c) {
  nn::ApbPolicyConfig a;
  a.num_tasks = c.num_tasks;
  a.obs_dim = c.obs_dim;
  a.act_dim = c.act_dim;
  a.hidden = c.hidden;
  a.shared_backbone = c.shared_backbone;
  return a;
}

nn::TwinCriticConfig CriticConfig(const Td3Config& c) {
  nn::TwinCriticConfig q;
  q.num_tasks = c.num_tasks;
  q.obs_dim = c.obs_dim;
  q.act_dim = c.act_dim;
  q.hidden = c.hidden;
  return q;
}

const Td3Config& Validated(const Td3Config& c) {
  c.Validate();
  return c;
}

}  // namespace

void Td3Config::Validate() const {
  if (num_tasks < 1) throw Error("td3 config: num_tasks must be >= 1");
  if (first_task < 0 || (total_tasks > 0 && first_task + num_tasks > total_tasks))
    throw Error("td3 config: tasks [first_task, first_task + num_tasks) must lie in total_tasks");
  if (obs_dim < 1 || act_dim < 1) throw Error("td3 config: obs_dim and act_dim must be >= 1");
  ValidateFields(*this, "td3 config");
}

Td3::Td3(const Td3Config& config)
    : config_(Validated(config)),
      actor_(std::make_unique<nn::ApbPolicy>(ActorConfig(config_))),
      actor_target_(std::make_unique<nn::ApbPolicy>(ActorConfig(config_))),
      critic_(std::make_unique<nn::TwinCritic>(CriticConfig(config_))),
      critic_target_(std::make_unique<nn::TwinCritic>(CriticConfig(config_))),
      batch_(config_.num_tasks, config_.batch_size, config_.obs_dim, config_.act_dim) {
  const int t = config_.num_tasks, first = config_.first_task;
  // the shared backbone's own stream, after every task's
  Rng shared_init = TaskStream(config_.seed, kInit, TotalTasks());
  if (config_.shared_backbone) actor_->InitBackboneFanIn(shared_init);
  for (int k = 0; k < t; ++k) {
    Rng init = TaskStream(config_.seed, kInit, first + k);
    if (!config_.shared_backbone) actor_->f().InitFanInUniform(k, init);
    actor_->InitAdaptersFanIn(k, init);
    critic_->InitFanInUniform(k, init);
    sample_rng_.push_back(TaskStream(config_.seed, kSample, first + k));
    noise_rng_.push_back(TaskStream(config_.seed, kTargetNoise, first + k));
  }
  if (config_.comm != nullptr && config_.shared_backbone) {
    dist::Communicator* comm = config_.comm;
    const int64_t total = TotalTasks();
    actor_->set_backbone_reducer(
        [comm, total](std::span<const float> parts, int64_t part_size, std::span<float> out) {
          comm->TreeSumAll(parts, part_size, total, out);
        });
  }
  nn::CopyParams(actor_->params(), actor_target_->params());
  nn::CopyParams(critic_->params(), critic_target_->params());

  actor_adam_ = std::make_unique<nn::Adam>(actor_->params(), nn::AdamConfig{config_.actor_lr});
  actor_adam_->SetLearningRate(actor_->backbone_group(),
                               config_.shared_backbone ? config_.backbone_lr : config_.actor_lr);
  critic_adam_ = std::make_unique<nn::Adam>(critic_->params(), nn::AdamConfig{config_.critic_lr});
  // every learner's share of a per-task actor group keeps its own Adam step count, so that one
  // learner's reset (apb.md §4) restarts its optimiser as if it trained alone
  UsePerTaskAdamSteps(actor_->params(), t, actor_adam_.get());

  const int64_t rows = batch_.rows();
  act_cache_ = actor_->MakeCache(t);
  actor_cache_ = actor_->MakeCache(rows);
  target_actor_cache_ = actor_target_->MakeCache(rows);
  critic_cache_ = critic_->MakeCache(rows);
  target_critic_cache_ = critic_target_->MakeCache(rows);
  next_action_.setZero(rows, config_.act_dim);
  target_y_.setZero(rows, 1);
  d_q1_.setZero(rows, 1);
  d_q2_.setZero(rows, 1);
  d_action_.setZero(rows, config_.act_dim);
}

void Td3::Act(nn::ConstMatrixView obs, int64_t rows_per_task, nn::MatrixView actions) {
  const int64_t rows = config_.num_tasks * rows_per_task;
  nn::CheckShape("Td3::Act obs", obs, rows, config_.obs_dim);
  nn::CheckShape("Td3::Act actions", actions, rows, config_.act_dim);
  if (rows > act_cache_.capacity) act_cache_ = actor_->MakeCache(rows);  // evaluation only
  actor_->Forward(obs, rows_per_task, act_cache_);
  const nn::ConstMatrixView a = actor_->Action(act_cache_, rows);
  std::copy_n(a.data, a.rows * a.cols, actions.data);
}

Td3UpdateStats Td3::Update(const MultiTaskReplay& replay) {
  LapTimer timer;
  replay.SampleStacked(sample_rng_, &batch_);
  timer.Lap(&timing_.sample);
  ++num_updates_;
  Td3UpdateStats stats;
  // ---- critic update ----
  ComputeTargets(batch_);
  timer.Lap(&timing_.targets);
  stats.critic_loss = CriticStep(batch_, &stats.mean_q);
  timer.Lap(&timing_.critic);
  // ---- delayed actor and target update ----
  if (num_updates_ % config_.policy_delay == 0) {
    stats.actor_loss = ActorStep(batch_);
    stats.actor_updated = true;
    timer.Lap(&timing_.actor);
    nn::PolyakUpdate(actor_->params(), config_.tau, actor_target_->params());
    nn::PolyakUpdate(critic_->params(), config_.tau, critic_target_->params());
    timer.Lap(&timing_.polyak);
  }
  return stats;
}

// y = r + γ · (1 - terminated) · min(Q1'(s', a'), Q2'(s', a')), a' = clip(π'(s') + clip(ε)).
void Td3::ComputeTargets(const StackedBatch& batch) {
  const int64_t b = batch.batch, rows = batch.rows(), da = config_.act_dim;
  const nn::ConstMatrixView next_obs{batch.next_obs.data(), rows, config_.obs_dim};
  actor_target_->Forward(next_obs, b, target_actor_cache_);
  const nn::ConstMatrixView mu = actor_target_->Action(target_actor_cache_, rows);
  const double sigma = config_.policy_noise, clip = config_.noise_clip;
  tbb::parallel_for(0, config_.num_tasks, [&](int k) {
    for (int64_t i = k * b * da; i < (k + 1) * b * da; ++i) {
      const double eps = std::clamp(sigma * noise_rng_[k].Normal(), -clip, clip);
      next_action_.data()[i] = static_cast<float>(std::clamp(mu.data[i] + eps, -1.0, 1.0));
    }
  });
  critic_target_->Forward(next_obs, nn::View(next_action_), b, nn::Heads::kBoth,
                          target_critic_cache_);
  const float* q1 = critic_target_->Q(target_critic_cache_, 0, rows).data;
  const float* q2 = critic_target_->Q(target_critic_cache_, 1, rows).data;
  const float gamma = static_cast<float>(config_.discount);
  for (int64_t r = 0; r < rows; ++r)
    target_y_(r, 0) = batch.reward[r] + gamma * batch.not_terminated[r] * std::min(q1[r], q2[r]);
}

// Loss of task k: mse(Q1, y) + mse(Q2, y) over its b rows.
double Td3::CriticStep(const StackedBatch& batch, double* mean_q) {
  const int64_t b = batch.batch, rows = batch.rows();
  const nn::ConstMatrixView obs{batch.obs.data(), rows, config_.obs_dim};
  const nn::ConstMatrixView act{batch.action.data(), rows, config_.act_dim};
  critic_->Forward(obs, act, b, nn::Heads::kBoth, critic_cache_);
  const float* q1 = critic_->Q(critic_cache_, 0, rows).data;
  const float* q2 = critic_->Q(critic_cache_, 1, rows).data;
  double loss = 0.0, q_sum = 0.0;
  const float scale = 2.0f / static_cast<float>(b);
  for (int64_t r = 0; r < rows; ++r) {
    const float e1 = q1[r] - target_y_(r, 0), e2 = q2[r] - target_y_(r, 0);
    d_q1_(r, 0) = scale * e1;
    d_q2_(r, 0) = scale * e2;
    loss += static_cast<double>(e1) * e1 + static_cast<double>(e2) * e2;
    q_sum += q1[r];
  }
  critic_->params().ZeroGrad();
  critic_->Backward(nn::View(d_q1_), nn::View(d_q2_), b, /*param_grads=*/true, critic_cache_,
                    nullptr);
  critic_adam_->Step(critic_->params());
  *mean_q = q_sum / rows;
  return loss / rows;  // = mean over tasks of each task's loss (equal batch sizes)
}

// Loss of task k: -mean Q1_k(s, π_k(s)); the shared backbone follows the mean over tasks.
double Td3::ActorStep(const StackedBatch& batch) {
  const int64_t b = batch.batch, rows = batch.rows();
  const nn::ConstMatrixView obs{batch.obs.data(), rows, config_.obs_dim};
  for (int64_t r = 0; r < rows; ++r) d_q1_(r, 0) = -1.0f / static_cast<float>(b);
  // π(s), Q1(s, π(s)) and dQ1/da need no weight gradient, so every row is independent: panels
  // of rows run through all three without a synchronisation between layers. The panels follow
  // the batch size only, so the bits do not depend on the thread count.
  const int64_t panels = (b + kActorPanelRows - 1) / kActorPanelRows;
  nn::MatrixView d_action = nn::View(d_action_);
  tbb::parallel_for(int64_t{0}, config_.num_tasks * panels, [&](int64_t job) {
    const int k = static_cast<int>(job / panels);
    const int64_t r0 = k * b + (job % panels) * kActorPanelRows;
    const int64_t n = std::min(kActorPanelRows, (k + 1) * b - r0);
    actor_->ForwardRows(k, obs, r0, n, actor_cache_, nn::Exec::kSerial);
    critic_->ForwardRows(k, obs, actor_->Action(actor_cache_, rows), r0, n, nn::Heads::kQ1,
                         critic_cache_, nn::Exec::kSerial);
    // critic weights stay untouched: only the gradient with respect to the action flows back
    critic_->BackwardRows(k, nn::View(d_q1_), nn::ConstMatrixView{}, r0, n,
                          /*param_grads=*/false, critic_cache_, &d_action, nn::Exec::kSerial);
  });
  const float* q1 = critic_->Q(critic_cache_, 0, rows).data;
  double loss = 0.0;
  for (int64_t r = 0; r < rows; ++r) loss -= q1[r];
  actor_->params().ZeroGrad();
  const float backbone_scale =
      config_.shared_backbone ? 1.0f / static_cast<float>(TotalTasks()) : 1.0f;
  actor_->Backward(obs, d_action, b, backbone_scale, actor_cache_, nullptr);
  actor_adam_->Step(actor_->params());
  return loss / rows;
}

}  // namespace apb::rl
