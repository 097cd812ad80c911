#include "rl/algos/vpg.h"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "common/error.h"
#include "nn/diag_gaussian.h"
#include "rl/algos/network_dims.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "rl/returns.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

constexpr uint64_t kInitStream = 0x0b9a'0000;


// Grows m to at least (rows x cols); the rows beyond `rows` are left as they are.
void Reserve(nn::RowMatrix& m, int64_t rows, int64_t cols) {
  if (m.rows() < rows || m.cols() != cols) m.setZero(rows, cols);
}

}  // namespace

VpgLearner::VpgLearner(const VpgConfig& config, const LearnerDims& dims, int envs_per_learner)
    : config_(config), dims_(dims), envs_per_learner_(envs_per_learner) {
  ValidateFields(config_, "vpg");
  const nn::Activation act =
      config_.activation == "relu" ? nn::Activation::kRelu : nn::Activation::kTanh;
  const int k = dims_.num_learners;
  mean_ = std::make_unique<nn::Mlp>(policy_params_, "mean", k,
                                    MlpDims(dims_.obs_dim, config_.hidden, dims_.act_dim), act,
                                    nn::Activation::kNone, policy_params_.AddGroup("mean"));
  log_std_ = std::make_unique<nn::LogStdParam>(policy_params_, "log_std", k, dims_.act_dim);
  policy_params_.Allocate();
  value_ = std::make_unique<nn::Mlp>(value_params_, "value", k,
                                     MlpDims(dims_.obs_dim, config_.hidden, 1), act,
                                     nn::Activation::kNone, value_params_.AddGroup("value"));
  value_params_.Allocate();
  for (int l = 0; l < k; ++l) {
    Rng init(dims_.seed, kInitStream + l);
    mean_->InitFanInUniform(l, init);
    value_->InitFanInUniform(l, init);
  }
  log_std_->Init(static_cast<float>(config_.init_std));
  policy_adam_ = std::make_unique<nn::Adam>(policy_params_, AdamWithLr(config_.policy_lr));
  value_adam_ = std::make_unique<nn::Adam>(value_params_, AdamWithLr(config_.value_lr));
  const int64_t n = static_cast<int64_t>(k) * envs_per_learner_;
  act_cache_ = mean_->MakeCache(n);
  eps_.setZero(n, dims_.act_dim);
}

VpgLearner::~VpgLearner() = default;

// ---- acting ----

void VpgLearner::Mean(nn::ConstMatrixView obs, int64_t rows_per_learner, nn::MlpCache& cache) {
  const int64_t rows = dims_.num_learners * rows_per_learner;
  if (rows > cache.capacity) cache = mean_->MakeCache(rows);  // evaluation, first update
  mean_->Forward(obs, rows_per_learner, cache);
}

void VpgLearner::Sample(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions,
                        std::span<float> log_prob) {
  const int64_t rows = obs.rows;
  Mean(obs, envs_per_learner_, act_cache_);
  const nn::DiagGaussian g{mean_->Output(act_cache_, rows), log_std_->Values()};
  Reserve(eps_, rows, dims_.act_dim);
  const nn::MatrixView eps = nn::TopRows(eps_, rows);
  nn::SampleStandardNormal(rngs, eps);
  nn::GaussianSample(g, eps, actions);
  nn::GaussianLogProb(g, actions, {log_prob.data(), rows, 1});
}

void VpgLearner::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                     std::span<Rng> rngs, nn::MatrixView actions) {
  const int64_t rows = obs.rows;
  Mean(obs, rows_per_learner, act_cache_);
  const nn::DiagGaussian g{mean_->Output(act_cache_, rows), log_std_->Values()};
  if (mode == ActionMode::kDeterministic) {
    std::copy_n(g.mean.data, rows * dims_.act_dim, actions.data);
    return;
  }
  Reserve(eps_, rows, dims_.act_dim);
  const nn::MatrixView eps = nn::TopRows(eps_, rows);
  nn::SampleStandardNormal(rngs, eps);
  nn::GaussianSample(g, eps, actions);
}

// ---- the update ----

// The rollout's rows regrouped by learner (learner k: its environments at every step, time
// major), the layout the per-learner networks and the broadcast log-std need.
void VpgLearner::Gather(const RolloutStore& rollout) {
  const RolloutShape s = rollout.shape();
  const int64_t rows = s.rows(), e = envs_per_learner_, ds = dims_.obs_dim, da = dims_.act_dim;
  order_.resize(rows);
  for (int l = 0; l < dims_.num_learners; ++l)
    for (int64_t t = 0; t < s.steps; ++t)
      for (int64_t j = 0; j < e; ++j)
        order_[(l * s.steps + t) * e + j] = t * s.num_envs + l * e + j;
  Reserve(obs_, rows, ds);
  Reserve(next_obs_, rows, ds);
  Reserve(action_, rows, da);
  for (int64_t i = 0; i < rows; ++i) {
    const int64_t src = order_[i];
    std::copy_n(rollout.obs().data() + src * ds, ds, obs_.data() + i * ds);
    std::copy_n(rollout.next_obs().data() + src * ds, ds, next_obs_.data() + i * ds);
    std::copy_n(rollout.action().data() + src * da, da, action_.data() + i * da);
  }
}

// GAE from the value network, in the rollout's order (where episode boundaries are read),
// then regrouped by learner and normalised per learner.
void VpgLearner::Advantages(const RolloutStore& rollout) {
  const RolloutShape s = rollout.shape();
  const int64_t rows = s.rows(), per = rows / dims_.num_learners;
  if (rows > value_cache_.capacity) value_cache_ = value_->MakeCache(rows);
  values_.resize(rows);
  next_values_.resize(rows);
  adv_.resize(rows);
  ret_.resize(rows);
  for (auto [in, out] : {std::pair{&obs_, &values_}, std::pair{&next_obs_, &next_values_}}) {
    value_->Forward(nn::TopRows(*in, rows), per, value_cache_);
    const float* v = value_->Output(value_cache_, rows).data;
    for (int64_t i = 0; i < rows; ++i) (*out)[order_[i]] = v[i];
  }
  Gae(s, rollout.reward(), values_, next_values_, rollout.terminated(), rollout.truncated(),
      config_.discount, config_.gae_lambda, adv_, ret_);
  Reserve(adv_grouped_, rows, 1);
  Reserve(ret_grouped_, rows, 1);
  for (int64_t i = 0; i < rows; ++i) {
    adv_grouped_(i, 0) = adv_[order_[i]];
    ret_grouped_(i, 0) = ret_[order_[i]];
  }
  for (int l = 0; l < dims_.num_learners; ++l)
    NormalizeInPlace({adv_grouped_.data() + l * per, static_cast<size_t>(per)});
}

// Loss of learner k: -mean over its rows of log π(a|s) A.
void VpgLearner::PolicyStep(int64_t per) {
  const int64_t rows = per * dims_.num_learners;
  Mean(nn::TopRows(obs_, rows), per, mean_cache_);
  const nn::DiagGaussian g{mean_->Output(mean_cache_, rows), log_std_->Values()};
  Reserve(log_prob_, rows, 1);
  Reserve(d_log_prob_, rows, 1);
  Reserve(d_mean_, rows, dims_.act_dim);
  const nn::ConstMatrixView action = nn::TopRows(action_, rows);
  nn::GaussianLogProb(g, action, nn::TopRows(log_prob_, rows));
  for (int64_t i = 0; i < rows; ++i) d_log_prob_(i, 0) = -adv_grouped_(i, 0) / per;
  policy_params_.ZeroGrad();
  d_mean_.topRows(rows).setZero();  // the Gaussian backward accumulates
  nn::GaussianLogProbBackward(g, action, nn::TopRows(d_log_prob_, rows),
                              {nn::TopRows(d_mean_, rows), log_std_->Grads()}, nn::MatrixView{});
  mean_->Backward(nn::TopRows(obs_, rows), nn::TopRows(d_mean_, rows), per, mean_cache_, 1.0f,
                  /*param_grads=*/true, nullptr);
  policy_adam_->Step(policy_params_);
}

// value_steps full-batch regression steps of V towards the GAE returns; the last loss.
double VpgLearner::ValueSteps(int64_t per) {
  const int64_t rows = per * dims_.num_learners;
  Reserve(d_v_, rows, 1);
  double loss = 0.0;
  for (int i = 0; i < config_.value_steps; ++i) {
    value_->Forward(nn::TopRows(obs_, rows), per, value_cache_);
    const float* v = value_->Output(value_cache_, rows).data;
    loss = 0.0;
    for (int64_t r = 0; r < rows; ++r) {
      const float err = v[r] - ret_grouped_(r, 0);
      d_v_(r, 0) = 2.0f * err / static_cast<float>(per);
      loss += static_cast<double>(err) * err;
    }
    value_params_.ZeroGrad();
    value_->Backward(nn::TopRows(obs_, rows), nn::TopRows(d_v_, rows), per, value_cache_, 1.0f,
                     /*param_grads=*/true, nullptr);
    value_adam_->Step(value_params_);
  }
  return loss / rows;
}

double VpgLearner::Update(const RolloutStore& rollout) {
  const auto start = Clock::now();
  const int64_t per = rollout.shape().rows() / dims_.num_learners;
  Gather(rollout);
  Advantages(rollout);
  PolicyStep(per);
  double surrogate = 0.0;
  for (int64_t i = 0; i < per * dims_.num_learners; ++i)
    surrogate -= static_cast<double>(log_prob_(i, 0)) * adv_grouped_(i, 0);
  const auto value_start = Clock::now();
  ValueSteps(per);
  value_seconds_ += std::chrono::duration<double>(Clock::now() - value_start).count();
  seconds_ += std::chrono::duration<double>(Clock::now() - start).count();
  return surrogate / (per * dims_.num_learners);
}

std::string VpgLearner::LearningStages() const {
  char line[96];
  std::snprintf(line, sizeof line, "policy and advantages %.2f, value %.2f",
                seconds_ - value_seconds_, value_seconds_);
  return line;
}

// ---- files ----
// Checkpoint: <group>/nn/{policy,value} nn entries with their Adam states.

void VpgLearner::Save(h5::File& f, const std::string& g) const {
  auto& self = const_cast<VpgLearner&>(*this);  // the entries only read
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/policy", &self.policy_params_, self.policy_adam_.get()},
      {g + "/nn/value", &self.value_params_, self.value_adam_.get()}};
  storage::WriteCheckpointEntries(f, entries);
}

void VpgLearner::Load(const h5::File& f, const std::string& g) {
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/policy", &policy_params_, policy_adam_.get()},
      {g + "/nn/value", &value_params_, value_adam_.get()}};
  storage::ReadCheckpointEntries(f, entries);
}

void VpgLearner::SavePolicy(const std::string& path, const std::string& family,
                            const std::vector<double>& params) const {
  SaveLearnerPolicy(path, policy_params_,
                    {"vpg-diag-gaussian", dims_.num_learners, dims_.obs_dim, dims_.act_dim,
                     config_.hidden, family, params});
}

std::unique_ptr<OnPolicyLoop> MakeVpgLoop(const VpgRunConfig& config) {
  auto learner = std::make_unique<VpgLearner>(config.vpg, LearnerDimsFor(config.loop),
                                              config.loop.envs_per_learner);
  return std::make_unique<OnPolicyLoop>(config.loop, std::move(learner));
}

}  // namespace apb::rl
