#include "rl/algos/sac.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "common/error.h"
#include "common/lap_timer.h"
#include "rl/algos/network_dims.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

enum Stream : uint64_t { kInit = 1, kSample = 2, kTargetAction = 3, kActorAction = 4 };
Rng LearnerStream(uint64_t seed, Stream purpose, int learner) {
  return Rng(seed, 0x5ac0'0000'0000ULL + (static_cast<uint64_t>(purpose) << 24) + learner);
}


}  // namespace

// ---- the networks ----

SacNetworks::SacNetworks(const SacConfig& c, const LearnerDims& d,
                         const std::vector<int64_t>& actor_hidden)
    : actor(actor_params, "actor", d.num_learners, MlpDims(d.obs_dim, actor_hidden, 2 * d.act_dim),
            nn::Activation::kRelu, nn::Activation::kNone, actor_params.AddGroup("actor")),
      critic({d.num_learners, d.obs_dim, d.act_dim, c.hidden}),
      critic_target({d.num_learners, d.obs_dim, d.act_dim, c.hidden}) {
  actor_params.Allocate();
  if (c.value_network) {
    for (auto* p : {&value_params, &value_target_params}) {
      auto mlp = std::make_unique<nn::Mlp>(*p, "value", d.num_learners,
                                           MlpDims(d.obs_dim, c.hidden, 1), nn::Activation::kRelu,
                                           nn::Activation::kNone, p->AddGroup("value"));
      p->Allocate();
      (p == &value_params ? value : value_target) = std::move(mlp);
    }
  }
  log_alpha =
      alpha_params.AddTensor("log_alpha", {d.num_learners}, alpha_params.AddGroup("alpha"));
  alpha_params.Allocate();
  for (int k = 0; k < d.num_learners; ++k) {
    Rng init = LearnerStream(d.seed, kInit, k);
    actor.InitFanInUniform(k, init);
    critic.InitFanInUniform(k, init);
    if (value) value->InitFanInUniform(k, init);
    alpha_params.Value(log_alpha)[k] = static_cast<float>(std::log(c.init_alpha));
  }
  nn::CopyParams(critic.params(), critic_target.params());
  if (value) nn::CopyParams(value_params, value_target_params);
  actor_adam = std::make_unique<nn::Adam>(actor_params, AdamWithLr(c.actor_lr));
  critic_adam = std::make_unique<nn::Adam>(critic.params(), AdamWithLr(c.critic_lr));
  if (value) value_adam = std::make_unique<nn::Adam>(value_params, AdamWithLr(c.critic_lr));
  alpha_adam = std::make_unique<nn::Adam>(alpha_params, AdamWithLr(c.alpha_lr));
}

SacLearner::SacLearner(const SacConfig& config, const LearnerDims& dims,
                       const SacOptions& options)
    : config_(config), dims_(dims), options_(options),
      actor_hidden_(options.actor_hidden.empty() ? config.hidden : options.actor_hidden),
      head_(dims.act_dim),
      batch_(dims.num_learners, config.batch_size, dims.obs_dim, dims.act_dim) {
  ValidateFields(config_, "sac");
  nets_ = std::make_unique<SacNetworks>(config_, dims_, actor_hidden_);
  for (int k = 0; k < dims_.num_learners; ++k) {
    sample_rng_.push_back(LearnerStream(dims_.seed, kSample, k));
    target_rng_.push_back(LearnerStream(dims_.seed, kTargetAction, k));
    actor_rng_.push_back(LearnerStream(dims_.seed, kActorAction, k));
  }
  const int64_t rows = batch_.rows();
  actor_cache_ = nets_->actor.MakeCache(rows);
  next_actor_cache_ = nets_->actor.MakeCache(rows);
  act_cache_ = nets_->actor.MakeCache(dims_.num_learners);
  head_cache_ = head_.MakeCache(rows);
  next_head_cache_ = head_.MakeCache(rows);
  act_head_cache_ = head_.MakeCache(dims_.num_learners);
  critic_cache_ = nets_->critic.MakeCache(rows);
  target_critic_cache_ = nets_->critic_target.MakeCache(rows);
  if (nets_->value) value_cache_ = nets_->value->MakeCache(rows);
  target_y_.setZero(rows, 1);
  sq_error_.assign(rows, 0.0);
  value_target_.setZero(rows, 1);
  d_q1_.setZero(rows, 1);
  d_q2_.setZero(rows, 1);
  d_v_.setZero(rows, 1);
  d_action_.setZero(rows, dims_.act_dim);
  d_log_prob_.setZero(rows, 1);
  d_out_.setZero(rows, 2 * dims_.act_dim);
}

SacLearner::~SacLearner() = default;

double SacLearner::alpha(int learner) const {
  return std::exp(static_cast<double>(nets_->alpha_params.Value(nets_->log_alpha)[learner]));
}

// ---- acting ----

void SacLearner::ActorForward(nn::ConstMatrixView obs, int64_t rows_per_learner,
                              std::span<Rng> streams, bool sample, nn::MlpCache& mlp_cache,
                              nn::TanhGaussianCache& head_cache) {
  const int64_t rows = dims_.num_learners * rows_per_learner;
  nets_->actor.Forward(obs, rows_per_learner, mlp_cache);
  const nn::ConstMatrixView out = nets_->actor.Output(mlp_cache, rows);
  if (sample) {
    head_.Sample(out, streams, head_cache);
  } else {
    head_.Mode(out, head_cache);
  }
}

void SacLearner::Explore(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) {
  ActorForward(obs, 1, rngs, true, act_cache_, act_head_cache_);
  const nn::ConstMatrixView a = head_.Action(act_head_cache_, dims_.num_learners);
  std::copy_n(a.data, a.rows * a.cols, actions.data);
}

void SacLearner::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                     std::span<Rng> rngs, nn::MatrixView actions) {
  const int64_t rows = dims_.num_learners * rows_per_learner;
  nn::CheckShape("SacLearner::Act actions", actions, rows, dims_.act_dim);
  if (rows > act_cache_.capacity) {  // evaluation only
    act_cache_ = nets_->actor.MakeCache(rows);
    act_head_cache_ = head_.MakeCache(rows);
  }
  ActorForward(obs, rows_per_learner, rngs, mode == ActionMode::kSampled, act_cache_,
               act_head_cache_);
  const nn::ConstMatrixView a = head_.Action(act_head_cache_, rows);
  std::copy_n(a.data, a.rows * a.cols, actions.data);
}

// ---- the update ----

double SacLearner::Update(const MultiTaskReplay& replay) {
  LapTimer timer;
  replay.SampleStacked(sample_rng_, &batch_);
  timer.Lap(&timing_.sample);
  return UpdateFromBatch(batch_);
}

double SacLearner::UpdateFromBatch(const StackedBatch& batch) {
  APB_CHECK(batch.num_tasks == dims_.num_learners && batch.batch == config_.batch_size &&
            batch.obs_dim == dims_.obs_dim && batch.act_dim == dims_.act_dim);
  LapTimer timer;
  ++num_updates_;
  const double critic_loss = CriticStep(batch);
  timer.Lap(&timing_.critic);
  ActorAndValueStep(batch);
  timer.Lap(&timing_.actor);
  if (config_.learn_alpha) AlphaStep(batch);
  timer.Lap(&timing_.alpha);
  PolyakStep();
  timer.Lap(&timing_.polyak);
  return critic_loss;
}

void SacLearner::PolyakStep() {
  if (nets_->value) {
    nn::PolyakUpdate(nets_->value_params, config_.tau, nets_->value_target_params);
  } else {
    nn::PolyakUpdate(nets_->critic.params(), config_.tau, nets_->critic_target.params());
  }
}

// y = scale r + γ (1 - terminated) (min Q'(s', a') - α log π(a'|s')), a' ~ π(s');
// with a V network y = scale r + γ (1 - terminated) V'(s'). Loss of learner k: mse(Q1, y) +
// mse(Q2, y) over its batch_size rows. Fills d_q1_, d_q2_ for the first `rows` rows of
// `batch` (rows_per_task per learner); returns their sum of squared errors.
double SacLearner::CriticErrors(const StackedBatch& batch, int64_t rows, int64_t rows_per_task) {
  SacNetworks& n = *nets_;
  const int64_t b = rows_per_task;
  const nn::ConstMatrixView obs{batch.obs.data(), rows, dims_.obs_dim};
  const nn::ConstMatrixView act{batch.action.data(), rows, dims_.act_dim};
  const nn::ConstMatrixView next_obs{batch.next_obs.data(), rows, dims_.obs_dim};
  const float gamma = static_cast<float>(config_.discount);
  const float scale = static_cast<float>(config_.reward_scale);
  if (n.value) {
    n.value_target->Forward(next_obs, b, value_cache_);
    const float* v = n.value_target->Output(value_cache_, rows).data;
    for (int64_t r = 0; r < rows; ++r)
      target_y_(r, 0) = scale * batch.reward[r] + gamma * batch.not_terminated[r] * v[r];
  } else {
    ActorForward(next_obs, b, target_rng_, true, next_actor_cache_, next_head_cache_);
    n.critic_target.Forward(next_obs, head_.Action(next_head_cache_, rows), b, nn::Heads::kBoth,
                            target_critic_cache_);
    const float* q1 = n.critic_target.Q(target_critic_cache_, 0, rows).data;
    const float* q2 = n.critic_target.Q(target_critic_cache_, 1, rows).data;
    const float* log_pi = head_.LogProb(next_head_cache_, rows).data;
    for (int64_t r = 0; r < rows; ++r) {
      const float soft_q = std::min(q1[r], q2[r]) - static_cast<float>(alpha(r / b)) * log_pi[r];
      target_y_(r, 0) = scale * batch.reward[r] + gamma * batch.not_terminated[r] * soft_q;
    }
  }
  n.critic.Forward(obs, act, b, nn::Heads::kBoth, critic_cache_);
  const float* q1 = n.critic.Q(critic_cache_, 0, rows).data;
  const float* q2 = n.critic.Q(critic_cache_, 1, rows).data;
  double loss = 0.0;
  const float grad_scale = 2.0f / static_cast<float>(config_.batch_size);
  for (int64_t r = 0; r < rows; ++r) {
    const float e1 = q1[r] - target_y_(r, 0), e2 = q2[r] - target_y_(r, 0);
    d_q1_(r, 0) = grad_scale * e1;
    d_q2_(r, 0) = grad_scale * e2;
    sq_error_[r] = static_cast<double>(e1) * e1 + static_cast<double>(e2) * e2;
    loss += sq_error_[r];
  }
  return loss;
}

double SacLearner::CriticStep(const StackedBatch& batch) {
  SacNetworks& n = *nets_;
  const double loss = CriticErrors(batch, batch.rows(), batch.batch);
  n.critic.params().ZeroGrad();
  n.critic.Backward(nn::View(d_q1_), nn::View(d_q2_), batch.batch, /*param_grads=*/true,
                    critic_cache_, nullptr);
  n.critic_adam->Step(n.critic.params());
  return loss / batch.rows();  // the mean over learners of each learner's loss
}

// Actor loss of learner k: mean over its batch_size rows of α log π(ã|s) - min Q(s, ã),
// ã ~ π(s) reparameterised (eps from `streams`); with a V network also V's loss,
// mse(V(s), min Q(s, ã) - α log π(ã|s)). Fills d_out_ (the actor's output gradient) and, with
// a V network, d_v_ for the first `rows` rows (rows_per_task per learner).
void SacLearner::ActorAndValueErrors(const StackedBatch& batch, int64_t rows,
                                     int64_t rows_per_task, std::span<Rng> streams) {
  SacNetworks& n = *nets_;
  const int64_t b = rows_per_task;
  const nn::ConstMatrixView obs{batch.obs.data(), rows, dims_.obs_dim};
  ActorForward(obs, b, streams, true, actor_cache_, head_cache_);
  n.critic.Forward(obs, head_.Action(head_cache_, rows), b, nn::Heads::kBoth, critic_cache_);
  const float* q1 = n.critic.Q(critic_cache_, 0, rows).data;
  const float* q2 = n.critic.Q(critic_cache_, 1, rows).data;
  const float* log_pi = head_.LogProb(head_cache_, rows).data;
  const float inv_b = 1.0f / static_cast<float>(config_.batch_size);
  for (int64_t r = 0; r < rows; ++r) {
    const float a = static_cast<float>(alpha(r / b));
    const bool first = q1[r] <= q2[r];  // the gradient of min Q flows through the smaller head
    d_q1_(r, 0) = first ? -inv_b : 0.0f;
    d_q2_(r, 0) = first ? 0.0f : -inv_b;
    d_log_prob_(r, 0) = a * inv_b;
    value_target_(r, 0) = std::min(q1[r], q2[r]) - a * log_pi[r];
  }
  // critic weights stay untouched: only d(-min Q)/dã flows back
  nn::MatrixView d_action = nn::TopRows(d_action_, rows);
  n.critic.Backward(nn::TopRows(d_q1_, rows), nn::TopRows(d_q2_, rows), b, /*param_grads=*/false,
                    critic_cache_, &d_action);
  const nn::ConstMatrixView out = n.actor.Output(actor_cache_, rows);
  const float per_element = 1.0f / static_cast<float>(config_.batch_size * dims_.act_dim);
  const nn::TanhGaussianRegularizer reg{
      static_cast<float>(options_.policy_mean_reg) * per_element,
      static_cast<float>(options_.policy_log_std_reg) * per_element};
  head_.Backward(out, d_action, nn::TopRows(d_log_prob_, rows), reg, head_cache_,
                 nn::TopRows(d_out_, rows));
  if (!n.value) return;
  n.value->Forward(obs, b, value_cache_);
  const float* v = n.value->Output(value_cache_, rows).data;
  for (int64_t r = 0; r < rows; ++r) d_v_(r, 0) = 2.0f * inv_b * (v[r] - value_target_(r, 0));
}

void SacLearner::ActorAndValueStep(const StackedBatch& batch) {
  SacNetworks& n = *nets_;
  const int64_t b = batch.batch;
  const nn::ConstMatrixView obs{batch.obs.data(), batch.rows(), dims_.obs_dim};
  ActorAndValueErrors(batch, batch.rows(), b, actor_rng_);
  n.actor_params.ZeroGrad();
  n.actor.Backward(obs, nn::View(d_out_), b, actor_cache_, 1.0f, /*param_grads=*/true, nullptr);
  n.actor_adam->Step(n.actor_params);
  if (!n.value) return;
  n.value_params.ZeroGrad();
  n.value->Backward(obs, nn::View(d_v_), b, value_cache_, 1.0f, /*param_grads=*/true, nullptr);
  n.value_adam->Step(n.value_params);
}

// Temperature loss of learner k: -mean log α_k (log π(ã|s) + target entropy), with the actor
// step's samples; its gradient with respect to log α_k is -mean(log π + target).
void SacLearner::AlphaStep(const StackedBatch& batch) {
  SacNetworks& n = *nets_;
  const int64_t b = batch.batch;
  const float* log_pi = head_.LogProb(head_cache_, batch.rows()).data;
  const double target = config_.target_entropy_per_dim * dims_.act_dim;
  float* grad = n.alpha_params.Grad(n.log_alpha);
  for (int k = 0; k < dims_.num_learners; ++k) {
    double sum = 0.0;
    for (int64_t r = k * b; r < (k + 1) * b; ++r) sum += log_pi[r] + target;
    grad[k] = static_cast<float>(-sum / b);
  }
  n.alpha_adam->Step(n.alpha_params);
}

std::string SacLearner::LearningStages() const {
  char line[160];
  std::snprintf(line, sizeof line, "sample %.2f, critic %.2f, actor %.2f, alpha %.2f, polyak %.2f",
                timing_.sample, timing_.critic, timing_.actor, timing_.alpha, timing_.polyak);
  return line;
}

// ---- files ----
// Checkpoint: <group>/nn/{actor,critic,critic_target,alpha[,value,value_target]} nn entries
// (with Adam where trained); <group>/num_updates (1); <group>/rng/{sample,target,actor} (n x 4).

namespace {

std::vector<storage::CheckpointEntry> Entries(SacNetworks& n, const std::string& g) {
  std::vector<storage::CheckpointEntry> e = {
      {g + "/nn/actor", &n.actor_params, n.actor_adam.get()},
      {g + "/nn/critic", &n.critic.params(), n.critic_adam.get()},
      {g + "/nn/critic_target", &n.critic_target.params(), nullptr},
      {g + "/nn/alpha", &n.alpha_params, n.alpha_adam.get()}};
  if (n.value) {
    e.push_back({g + "/nn/value", &n.value_params, n.value_adam.get()});
    e.push_back({g + "/nn/value_target", &n.value_target_params, nullptr});
  }
  return e;
}

}  // namespace

void SacLearner::Save(h5::File& f, const std::string& g) const {
  storage::WriteCheckpointEntries(f, Entries(*nets_, g));  // the entries only read
  WriteVector(f, g + "/num_updates", std::vector<int64_t>{num_updates_});
  const hsize_t n = dims_.num_learners;
  WriteVector(f, g + "/rng/sample", PackStates(sample_rng_), {n, 4});
  WriteVector(f, g + "/rng/target", PackStates(target_rng_), {n, 4});
  WriteVector(f, g + "/rng/actor", PackStates(actor_rng_), {n, 4});
}

void SacLearner::Load(const h5::File& f, const std::string& g) {
  const hsize_t n = dims_.num_learners;
  const int64_t updates = ReadVector<int64_t>(f, g + "/num_updates", {1})[0];
  if (updates < 0) f.Fail(g + "/num_updates", "negative (corrupt data)");
  const auto sample = ReadVector<uint64_t>(f, g + "/rng/sample", {n, 4});
  const auto target = ReadVector<uint64_t>(f, g + "/rng/target", {n, 4});
  const auto actor = ReadVector<uint64_t>(f, g + "/rng/actor", {n, 4});
  storage::ReadCheckpointEntries(f, Entries(*nets_, g));
  UnpackStates(sample, sample_rng_);
  UnpackStates(target, target_rng_);
  UnpackStates(actor, actor_rng_);
  num_updates_ = updates;
}

void SacLearner::SavePolicy(const std::string& path, const std::string& family,
                            const std::vector<double>& params) const {
  SaveLearnerPolicy(path, nets_->actor_params,
                    {"sac-tanh-gaussian", dims_.num_learners, dims_.obs_dim, dims_.act_dim,
                     actor_hidden_, family, params});
}

std::unique_ptr<OffPolicyLoop> MakeSacLoop(const SacRunConfig& config) {
  auto learner = std::make_unique<SacLearner>(config.sac, LearnerDimsFor(config.loop));
  return std::make_unique<OffPolicyLoop>(config.loop, std::move(learner));
}

}  // namespace apb::rl
