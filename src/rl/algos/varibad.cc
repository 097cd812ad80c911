#include "rl/algos/varibad.h"

#include <chrono>
#include <cstdio>

#include "common/error.h"
#include "nn/diag_gaussian.h"
#include "nn/grad_clip.h"
#include "rl/algos/network_dims.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "rl/returns.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

constexpr uint64_t kInitStream = 0x7ab0'0000;
constexpr uint64_t kPpoStream = 0x7ab0'0001;
constexpr uint64_t kVaeStream = 0x7ab0'0002;
constexpr uint64_t kVaeInitSalt = 0x7ab0'7ae0'0000'0003ULL;
constexpr float kRewardClip = 10.0f;  // VecNormalize's cliprew

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

VaribadLearner::VaribadLearner(const VaribadConfig& config, const LearnerDims& dims,
                               int envs_per_learner, int64_t rollout_steps)
    : config_(config),
      dims_(dims),
      num_envs_(dims.num_learners * envs_per_learner),
      rollout_steps_(rollout_steps),
      in_dim_(dims.obs_dim + 2 * config.vae.encoder.latent),
      buffer_(config.buffer_trajectories, rollout_steps, dims.obs_dim, dims.act_dim),
      obs_norm_(dims.obs_dim),
      belief_norm_(2 * config.vae.encoder.latent),
      return_norm_(1),
      ppo_rng_(dims.seed, kPpoStream),
      vae_rng_(dims.seed, kVaeStream) {
  ValidateFields(config_, "varibad");
  const auto tanh = nn::Activation::kTanh, none = nn::Activation::kNone;
  mean_ = std::make_unique<nn::Mlp>(policy_params_, "mean", 1,
                                    MlpDims(in_dim_, config_.policy_hidden, dims_.act_dim), tanh,
                                    none, policy_params_.AddGroup("mean"));
  log_std_ = std::make_unique<nn::LogStdParam>(policy_params_, "log_std", 1, dims_.act_dim);
  value_ = std::make_unique<nn::Mlp>(policy_params_, "value", 1,
                                     MlpDims(in_dim_, config_.policy_hidden, 1), tanh, none,
                                     policy_params_.AddGroup("value"));
  policy_params_.Allocate();
  Rng init(dims_.seed, kInitStream);
  mean_->InitFanInUniform(0, init);
  value_->InitFanInUniform(0, init);
  log_std_->Init(static_cast<float>(config_.init_std));
  nn::AdamConfig adam;
  adam.learning_rate = config_.ppo.learning_rate;
  adam.eps = 1e-8f;
  adam_ = std::make_unique<nn::Adam>(policy_params_, adam);
  vae_ = std::make_unique<VaribadVae>(config_.vae, dims_.obs_dim, dims_.act_dim,
                                      dims_.seed ^ kVaeInitSalt);
  rollout_belief_.reserve(rollout_steps_ * num_envs_ * 2 * config_.vae.encoder.latent);
  ResetContext(num_envs_);
}

VaribadLearner::~VaribadLearner() = default;

// ---- acting ----

void VaribadLearner::PolicyInput(nn::ConstMatrixView obs, const float* belief, int64_t rows,
                                 nn::RowMatrix& x) const {
  const int64_t ds = dims_.obs_dim, db = 2 * config_.vae.encoder.latent;
  x.resize(rows, in_dim_);
  if (config_.norm_obs) {
    obs_norm_.Normalize(obs.data, rows, 0.0f, x.data(), in_dim_);
  } else {
    for (int64_t r = 0; r < rows; ++r) std::copy_n(obs.Row(r), ds, x.data() + r * in_dim_);
  }
  if (config_.norm_belief) {
    belief_norm_.Normalize(belief, rows, 0.0f, x.data() + ds, in_dim_);
  } else {
    for (int64_t r = 0; r < rows; ++r) std::copy_n(belief + r * db, db, x.data() + r * in_dim_ + ds);
  }
}

void VaribadLearner::Mean(nn::ConstMatrixView x) {
  if (x.rows > act_cache_.capacity) act_cache_ = mean_->MakeCache(x.rows);
  mean_->Forward(x, x.rows, act_cache_);
}

void VaribadLearner::Sample(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions,
                            std::span<float> log_prob) {
  const int64_t rows = obs.rows;
  if (rows != belief_.rows()) {
    throw Error("varibad: acting on " + std::to_string(rows) + " rows with a context of " +
                std::to_string(belief_.rows()) + " environments");
  }
  rollout_belief_.insert(rollout_belief_.end(), belief_.data(), belief_.data() + belief_.size());
  PolicyInput(obs, belief_.data(), rows, x_);
  Mean(nn::View(x_));
  const nn::DiagGaussian g{mean_->Output(act_cache_, rows), log_std_->Values()};
  eps_.resize(rows, dims_.act_dim);
  nn::SampleStandardNormal(rngs, nn::View(eps_));
  nn::GaussianSample(g, nn::View(eps_), actions);
  nn::GaussianLogProb(g, actions, {log_prob.data(), rows, 1});
}

void VaribadLearner::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                         std::span<Rng> rngs, nn::MatrixView actions) {
  const int64_t rows = obs.rows;
  if (rows != belief_.rows()) {
    throw Error("varibad: evaluating " + std::to_string(rows) + " rows with a context of " +
                std::to_string(belief_.rows()) + " environments");
  }
  PolicyInput(obs, belief_.data(), rows, x_);
  Mean(nn::View(x_));
  const nn::DiagGaussian g{mean_->Output(act_cache_, rows), log_std_->Values()};
  if (mode == ActionMode::kDeterministic) {
    std::copy_n(g.mean.data, rows * dims_.act_dim, actions.data);
    return;
  }
  eps_.resize(rows, dims_.act_dim);
  nn::SampleStandardNormal(rngs, nn::View(eps_));
  nn::GaussianSample(g, nn::View(eps_), actions);
}

void VaribadLearner::ResetContext(int num_envs) {
  const VaribadEncoder& enc = vae_->encoder();
  hidden_.setZero(num_envs, enc.hidden());
  belief_.resize(num_envs, 2 * enc.latent());
  enc.Prior(nn::View(belief_));
  if (step_cache_.gru.max_batch < num_envs) step_cache_ = enc.MakeCache(1, num_envs);
  rollout_belief_.clear();
}

void VaribadLearner::ObserveContext(const StepRows& s) {
  const int64_t n = s.num_envs;
  vae_->encoder().Step({s.action.data(), n, s.act_dim}, {s.reward.data(), n, 1},
                       {s.next_obs.data(), n, s.obs_dim}, nn::View(hidden_), nn::View(belief_),
                       step_cache_);
}

// ---- the update ----

// GAE over the whole meta-episode (the rollout's end is its only boundary) on the scaled
// rewards, from the values of the beliefs acted on and of those after each step.
void VaribadLearner::Advantages(const RolloutStore& rollout) {
  const RolloutShape s = rollout.shape();
  const int64_t rows = s.rows(), n = s.num_envs, db = 2 * config_.vae.encoder.latent;
  next_belief_.assign(rollout_belief_.begin() + n * db, rollout_belief_.end());
  next_belief_.insert(next_belief_.end(), belief_.data(), belief_.data() + belief_.size());
  PolicyInput({rollout.obs().data(), rows, dims_.obs_dim}, rollout_belief_.data(), rows, x_all_);
  PolicyInput({rollout.next_obs().data(), rows, dims_.obs_dim}, next_belief_.data(), rows, x_next_);
  if (rows > value_cache_.capacity) value_cache_ = value_->MakeCache(rows);
  for (auto [x, out] : {std::pair{&x_all_, &values_}, std::pair{&x_next_, &next_values_}}) {
    value_->Forward(nn::View(*x), rows, value_cache_);
    const float* v = value_->Output(value_cache_, rows).data;
    out->assign(v, v + rows);
  }
  reward_.assign(rollout.reward().begin(), rollout.reward().end());
  if (config_.norm_reward) {
    std::vector<float> ret(rows);
    std::vector<double> running(n, 0.0);
    for (int64_t i = 0; i < rows; ++i) {
      running[i % n] = running[i % n] * config_.ppo.discount + reward_[i];
      ret[i] = static_cast<float>(running[i % n]);
    }
    return_norm_.Update(ret.data(), rows);
    for (float& r : reward_) r = return_norm_.Scale(r, kRewardClip);
  }
  bamdp_end_.assign(rows, 0);
  std::fill(bamdp_end_.end() - n, bamdp_end_.end(), uint8_t{1});
  adv_.resize(rows);
  ret_.resize(rows);
  Gae(s, reward_, values_, next_values_, rollout.terminated(), bamdp_end_, config_.ppo.discount,
      config_.ppo.gae_lambda, adv_, ret_);
  NormalizeInPlace(adv_, 1e-5);
}

double VaribadLearner::Minibatch(const RolloutStore& rollout, std::span<const int64_t> idx) {
  const int64_t mb = static_cast<int64_t>(idx.size()), da = dims_.act_dim;
  const PpoConfig& p = config_.ppo;
  x_mb_.resize(mb, in_dim_);
  a_mb_.resize(mb, da);
  old_lp_mb_.resize(mb);
  adv_mb_.resize(mb);
  ret_mb_.resize(mb);
  old_v_mb_.resize(mb);
  for (int64_t i = 0; i < mb; ++i) {
    const int64_t r = idx[i];
    x_mb_.row(i) = x_all_.row(r);
    std::copy_n(rollout.action().data() + r * da, da, a_mb_.row(i).data());
    old_lp_mb_[i] = rollout.log_prob()[r];
    adv_mb_[i] = adv_[r];
    ret_mb_[i] = ret_[r];
    old_v_mb_[i] = values_[r];
  }
  policy_params_.ZeroGrad();
  if (mb > mean_cache_.capacity) mean_cache_ = mean_->MakeCache(mb);
  mean_->Forward(nn::View(x_mb_), mb, mean_cache_);
  const nn::DiagGaussian g{mean_->Output(mean_cache_, mb), log_std_->Values()};
  lp_mb_.resize(mb, 1);
  nn::GaussianLogProb(g, nn::View(a_mb_), nn::View(lp_mb_));
  d_lp_.resize(mb);
  const double action_loss = PpoPolicyLoss({lp_mb_.data(), size_t(mb)}, old_lp_mb_, adv_mb_,
                                           p.clip, d_lp_);
  ent_mb_.resize(mb, 1);
  nn::GaussianEntropy(log_std_->Values(), nn::View(ent_mb_));
  const double entropy = ent_mb_.mean();
  d_ent_mb_.setConstant(mb, 1, static_cast<float>(-p.entropy_coef / mb));
  nn::GaussianEntropyBackward(log_std_->Values(), nn::View(d_ent_mb_), log_std_->Grads());
  d_mean_mb_.setZero(mb, da);
  nn::GaussianLogProbBackward(g, nn::View(a_mb_), {d_lp_.data(), mb, 1},
                              {nn::View(d_mean_mb_), log_std_->Grads()}, nn::MatrixView{});
  mean_->Backward(nn::View(x_mb_), nn::View(d_mean_mb_), mb, mean_cache_, 1.0f, true, nullptr);
  if (mb > value_cache_.capacity) value_cache_ = value_->MakeCache(mb);
  value_->Forward(nn::View(x_mb_), mb, value_cache_);
  const float* v = value_->Output(value_cache_, mb).data;
  v_mb_.assign(v, v + mb);
  d_v_.resize(mb);
  const double value_loss = PpoValueLoss(v_mb_, old_v_mb_, ret_mb_, p.clip, p.huber_value_loss,
                                         p.clipped_value_loss, d_v_);
  d_v_mb_.resize(mb, 1);
  for (int64_t i = 0; i < mb; ++i) d_v_mb_(i, 0) = static_cast<float>(p.value_coef * d_v_[i]);
  value_->Backward(nn::View(x_mb_), nn::View(d_v_mb_), mb, value_cache_, 1.0f, true, nullptr);
  nn::ClipGradNorm(p.max_grad_norm, policy_params_);
  adam_->Step(policy_params_);
  return action_loss + p.value_coef * value_loss - p.entropy_coef * entropy;
}

double VaribadLearner::PpoEpochs(const RolloutStore& rollout) {
  const int64_t rows = rollout.shape().rows(), mb = rows / config_.ppo.minibatches;
  if (mb < 1) throw Error("varibad: fewer rollout rows than PPO minibatches");
  double loss = 0.0;
  int count = 0;
  for (int epoch = 0; epoch < config_.ppo.epochs; ++epoch) {
    PpoPermutation(rows, ppo_rng_, perm_);
    for (int m = 0; m < config_.ppo.minibatches; ++m, ++count)
      loss += Minibatch(rollout, std::span<const int64_t>(perm_).subspan(m * mb, mb));
  }
  return loss / count;
}

double VaribadLearner::Update(const RolloutStore& rollout) {
  const RolloutShape s = rollout.shape();
  const int64_t rows = s.rows(), db = 2 * config_.vae.encoder.latent;
  if (s.num_envs != num_envs_ || s.steps != rollout_steps_ ||
      static_cast<int64_t>(rollout_belief_.size()) != rows * db) {
    throw Error("varibad: an update needs a whole " + std::to_string(rollout_steps_) +
                "-step rollout of " + std::to_string(num_envs_) +
                " environments acted on by this learner since its context was reset");
  }
  const auto ppo_start = Clock::now();
  Advantages(rollout);
  const double loss = PpoEpochs(rollout);
  obs_norm_.Update(rollout.obs().data(), rows);
  belief_norm_.Update(rollout_belief_.data(), rows);
  ppo_seconds_ += Since(ppo_start);
  const auto vae_start = Clock::now();
  buffer_.Add(rollout);
  for (int i = 0; i < config_.vae_updates; ++i) last_vae_ = vae_->Update(buffer_, vae_rng_);
  vae_seconds_ += Since(vae_start);
  rollout_belief_.clear();
  return loss;
}

std::string VaribadLearner::LearningStages() const {
  char line[96];
  std::snprintf(line, sizeof line, "ppo %.2f, vae %.2f", ppo_seconds_, vae_seconds_);
  return line;
}

// ---- files ----
// Checkpoint: <group>/nn/{policy,vae} nn entries with their Adam states; <group>/buffer (the
// VAE's trajectories); <group>/norm/{obs,belief,return}; <group>/rng/{ppo,vae} (4 each).
// Checkpoints fall between iterations, where the context is reset anyway.

void VaribadLearner::Save(h5::File& f, const std::string& g) const {
  auto& self = const_cast<VaribadLearner&>(*this);  // the entries only read
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/policy", &self.policy_params_, self.adam_.get()},
      {g + "/nn/vae", &self.vae_->params(), &self.vae_->adam()}};
  storage::WriteCheckpointEntries(f, entries);
  buffer_.Save(f, g + "/buffer");
  obs_norm_.Save(f, g + "/norm/obs");
  belief_norm_.Save(f, g + "/norm/belief");
  return_norm_.Save(f, g + "/norm/return");
  WriteVector(f, g + "/rng/ppo", PackStates(std::span<const Rng>(&ppo_rng_, 1)));
  WriteVector(f, g + "/rng/vae", PackStates(std::span<const Rng>(&vae_rng_, 1)));
}

void VaribadLearner::Load(const h5::File& f, const std::string& g) {
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/policy", &policy_params_, adam_.get()},
      {g + "/nn/vae", &vae_->params(), &vae_->adam()}};
  storage::ReadCheckpointEntries(f, entries);
  buffer_.Load(f, g + "/buffer");
  obs_norm_.Load(f, g + "/norm/obs");
  belief_norm_.Load(f, g + "/norm/belief");
  return_norm_.Load(f, g + "/norm/return");
  UnpackStates(ReadVector<uint64_t>(f, g + "/rng/ppo", {4}), std::span<Rng>(&ppo_rng_, 1));
  UnpackStates(ReadVector<uint64_t>(f, g + "/rng/vae", {4}), std::span<Rng>(&vae_rng_, 1));
}

// The policy file holds everything acting needs: the policy ("actor": mean, log-std and value
// networks over [obs, μ, log σ²]), the VAE whose encoder makes the belief ("vae"), the input
// normalisers and VariBAD's configuration as TOML.
void VaribadLearner::SavePolicy(const std::string& path, const std::string& family,
                                const std::vector<double>& params) const {
  auto more = [&](h5::File& f) {
    const storage::CheckpointEntry vae[] = {
        {"vae", &const_cast<nn::ParamSet&>(vae_->params()), nullptr}};  // only read
    storage::WriteCheckpointEntries(f, vae);
    obs_norm_.Save(f, "norm/obs");
    belief_norm_.Save(f, "norm/belief");
    const char* header = "the VariBAD learner's keys, tables relative to [varibad]";
    f.WriteAttribute("/", "varibad_config", ConfigToToml(config_, header));
  };
  SaveLearnerPolicy(path, policy_params_,
                    {"varibad-belief-policy", 1, in_dim_, dims_.act_dim, config_.policy_hidden,
                     family, params},
                    more);
}

std::unique_ptr<OnPolicyLoop> MakeVaribadLoop(const VaribadRunConfig& config) {
  const OnPolicyConfig& loop = config.loop;
  if (!loop.reset_each_iteration || loop.steps % loop.rollout_steps != 0) {
    throw Error("varibad: every iteration must be one whole meta-episode: reset_each_iteration "
                "true and steps a multiple of rollout_steps (" + std::to_string(loop.steps) +
                " steps, " + std::to_string(loop.rollout_steps) + " per rollout)");
  }
  auto learner = std::make_unique<VaribadLearner>(config.varibad, LearnerDimsFor(loop),
                                                  loop.envs_per_learner, loop.rollout_steps);
  return std::make_unique<OnPolicyLoop>(loop, std::move(learner));
}

}  // namespace apb::rl
