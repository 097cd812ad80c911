#include "rl/algos/pearl.h"

#include <algorithm>
#include <cstdio>

#include "common/error.h"
#include "common/lap_timer.h"
#include "nn/diag_gaussian.h"
#include "rl/algos/network_dims.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

enum Stream : uint64_t { kInit = 1, kTask = 2, kContext = 3, kBatch = 4, kZ = 5, kCollect = 6, kEval = 7 };
Rng PearlStream(uint64_t seed, Stream purpose, int index = 0) {
  return Rng(seed, 0x9ea1'0000'0000ULL + (static_cast<uint64_t>(purpose) << 24) + index);
}

SacConfig PerStep(SacConfig sac, const PearlConfig& c) {
  sac.batch_size *= c.meta_batch;  // the meta-batch's tasks are one batch of the shared nets
  return sac;
}

// Transition i of `b` as a context row: s, a, r (and s').
void ContextRow(const ReplayBuffer& b, int64_t i, bool next_obs, float* out) {
  const int ds = b.obs_dim(), da = b.act_dim();
  out = std::copy_n(b.obs().data() + i * ds, ds, out);
  out = std::copy_n(b.action().data() + i * da, da, out);
  *out++ = b.reward()[i];
  if (next_obs) std::copy_n(b.next_obs().data() + i * ds, ds, out);
}

}  // namespace

SacConfig PearlSacDefaults() {
  SacConfig s;
  s.hidden = {300, 300, 300};
  s.batch_size = 256;
  s.discount = 0.99;
  s.tau = 0.005f;
  s.actor_lr = s.critic_lr = 3e-4f;
  s.learn_alpha = false;
  s.init_alpha = 1.0;
  s.reward_scale = 5.0;
  s.value_network = true;
  return s;
}

PearlLearner::PearlLearner(const PearlConfig& config, const SacConfig& sac, const PearlDims& dims)
    : config_(config), sac_config_(sac), dims_(dims),
      task_rng_(PearlStream(dims.seed, kTask)), context_rng_(PearlStream(dims.seed, kContext)),
      batch_rng_(PearlStream(dims.seed, kBatch)), z_rng_(PearlStream(dims.seed, kZ)),
      collect_rng_(PearlStream(dims.seed, kCollect)),
      narrow_(config.meta_batch, sac.batch_size, dims.obs_dim, dims.act_dim),
      wide_(1, config.meta_batch * sac.batch_size, dims.obs_dim + config.latent, dims.act_dim) {
  ValidateFields(config_, "pearl");
  ValidateFields(sac_config_, "sac");
  if (!sac_config_.value_network) throw Error("pearl: sac.value_network must be true (SAC v1)");
  if (dims.num_train_tasks < 1) throw Error("pearl: needs at least one training task");
  const int l = config_.latent, ds = dims.obs_dim;
  sac_ = std::make_unique<SacLearner>(
      PerStep(sac_config_, config_), LearnerDims{1, ds + l, dims.act_dim, dims.seed},
      SacOptions{config_.policy_hidden, config_.policy_mean_reg, config_.policy_log_std_reg});
  encoder_ = std::make_unique<nn::ContextEncoder>(
      encoder_params_, "encoder",
      nn::ContextEncoderConfig{context_dim(), config_.encoder_hidden, l},
      encoder_params_.AddGroup("encoder"));
  encoder_params_.Allocate();
  Rng init = PearlStream(dims.seed, kInit);
  encoder_->InitFanInUniform(init);
  encoder_adam_ = std::make_unique<nn::Adam>(encoder_params_, AdamWithLr(config_.encoder_lr));
  const int64_t ctx_rows = static_cast<int64_t>(config_.meta_batch) * config_.embedding_batch;
  context_.setZero(ctx_rows, context_dim());
  offsets_.resize(config_.meta_batch + 1);
  for (int k = 0; k <= config_.meta_batch; ++k) offsets_[k] = int64_t{k} * config_.embedding_batch;
  train_cache_ = encoder_->MakeCache(ctx_rows, config_.meta_batch);
  act_cache_ = encoder_->MakeCache(config_.embedding_batch, 1);
  act_context_.setZero(config_.embedding_batch, context_dim());
  d_obs_.setZero(wide_.rows(), ds + l);
  d_z_.setZero(config_.meta_batch, l);
}

PearlLearner::~PearlLearner() = default;

int PearlLearner::context_dim() const {
  return dims_.obs_dim * (config_.next_obs_in_context ? 2 : 1) + dims_.act_dim + 1;
}

// ---- the update ----

void PearlLearner::CopyContext(const ReplayBuffer& b, int64_t n, Rng& rng, float* out) const {
  if (b.size() == 0) throw Error("pearl: a task's encoder buffer is empty");
  for (int64_t i = 0; i < n; ++i)
    ContextRow(b, static_cast<int64_t>(rng.Below(b.size())), config_.next_obs_in_context,
               out + i * context_dim());
}

void PearlLearner::SampleMetaBatch(const MultiTaskReplay& rl, const MultiTaskReplay& enc) {
  const int b = sac_config_.batch_size, ds = dims_.obs_dim, da = dims_.act_dim;
  for (int k = 0; k < config_.meta_batch; ++k) {
    const int task = static_cast<int>(task_rng_.Below(dims_.num_train_tasks));
    CopyContext(enc.task(task), config_.embedding_batch, context_rng_,
                context_.data() + offsets_[k] * context_dim());
    const size_t r0 = static_cast<size_t>(k) * b;
    if (rl.task(task).size() == 0) throw Error("pearl: training task " + std::to_string(task) +
                                               " has no transitions (initial_steps = 0?)");
    rl.task(task).Sample(b, batch_rng_, narrow_.obs.data() + r0 * ds,
                         narrow_.action.data() + r0 * da, narrow_.reward.data() + r0,
                         narrow_.next_obs.data() + r0 * ds, narrow_.not_terminated.data() + r0);
  }
}

void PearlLearner::SumZGradients(nn::ConstMatrixView d_obs, int64_t rows_per_task, int obs_dim,
                                 nn::MatrixView d_z) {
  const int64_t l = d_z.cols;
  nn::CheckShape("PearlLearner d_obs", d_obs, d_z.rows * rows_per_task, obs_dim + l);
  for (int64_t k = 0; k < d_z.rows; ++k)
    for (int64_t j = 0; j < l; ++j) {
      double sum = 0.0;
      for (int64_t r = k * rows_per_task; r < (k + 1) * rows_per_task; ++r)
        sum += d_obs.Row(r)[obs_dim + j];
      d_z.Row(k)[j] = static_cast<float>(sum);
    }
}

double PearlLearner::Update(const MultiTaskReplay& rl, const MultiTaskReplay& enc) {
  LapTimer timer;
  SampleMetaBatch(rl, enc);
  encoder_->Infer(nn::View(context_), offsets_, train_cache_);
  std::span<Rng> z_stream(&z_rng_, 1);
  encoder_->SampleZ(z_stream, train_cache_);
  last_kl_ = encoder_->KlSum(train_cache_);
  // [s | z] and [s' | z], z of the row's task
  const int b = sac_config_.batch_size, ds = dims_.obs_dim, l = config_.latent;
  const nn::ConstMatrixView z = encoder_->Z(train_cache_);
  for (int64_t r = 0; r < wide_.rows(); ++r) {
    const float* zr = z.Row(r / b);
    float* o = wide_.obs.data() + r * (ds + l);
    float* no = wide_.next_obs.data() + r * (ds + l);
    std::copy_n(zr, l, std::copy_n(narrow_.obs.data() + r * ds, ds, o));
    std::copy_n(zr, l, std::copy_n(narrow_.next_obs.data() + r * ds, ds, no));
  }
  std::copy(narrow_.action.begin(), narrow_.action.end(), wide_.action.begin());
  std::copy(narrow_.reward.begin(), narrow_.reward.end(), wide_.reward.begin());
  std::copy(narrow_.not_terminated.begin(), narrow_.not_terminated.end(),
            wide_.not_terminated.begin());
  timer.Lap(&encoder_seconds_);
  nn::MatrixView d_obs = nn::View(d_obs_);
  const double loss = sac_->UpdateFromBatch(wide_, &d_obs);
  double sac_seconds = 0.0;  // the SAC learner times its own stages
  timer.Lap(&sac_seconds);
  SumZGradients(nn::View(d_obs_), b, ds, nn::View(d_z_));
  encoder_params_.ZeroGrad();
  encoder_->Backward(nn::View(context_), nn::View(d_z_), static_cast<float>(config_.kl_lambda),
                     train_cache_);
  encoder_adam_->Step(encoder_params_);
  timer.Lap(&encoder_seconds_);
  return loss;
}

std::string PearlLearner::LearningStages() const {
  char line[240];
  std::snprintf(line, sizeof line, "%s, meta-batch and encoder %.2f", sac_->LearningStages().c_str(),
                encoder_seconds_);
  return line;
}

// ---- acting ----

void PearlLearner::InferOne(const float* context, int64_t n, Rng& rng, float* z) {
  if (n > act_cache_.capacity) act_cache_ = encoder_->MakeCache(n, 1);
  const int64_t offsets[2] = {0, n};
  encoder_->Infer({context, n, context_dim()}, offsets, act_cache_);
  std::span<Rng> stream(&rng, 1);
  encoder_->SampleZ(stream, act_cache_);
  std::copy_n(encoder_->Z(act_cache_).data, config_.latent, z);
}

void PearlLearner::SetPriorZ(int env, int num_envs) {
  if (collect_z_.rows() != num_envs) collect_z_.setZero(num_envs, config_.latent);
  for (int j = 0; j < config_.latent; ++j)
    collect_z_(env, j) = static_cast<float>(collect_rng_.Normal());
}

void PearlLearner::SetPosteriorZ(int env, int num_envs, const ReplayBuffer& encoder_buffer) {
  if (collect_z_.rows() != num_envs) collect_z_.setZero(num_envs, config_.latent);
  CopyContext(encoder_buffer, config_.embedding_batch, collect_rng_, act_context_.data());
  InferOne(act_context_.data(), config_.embedding_batch, collect_rng_, &collect_z_(env, 0));
}

void PearlLearner::ActWithZ(nn::ConstMatrixView obs, const nn::RowMatrix& z, ActionMode mode,
                            std::span<Rng> rngs, nn::MatrixView actions) {
  const int ds = dims_.obs_dim, l = config_.latent;
  if (z.rows() != obs.rows) throw Error("pearl: acting rows differ from the envs' task latents");
  if (wide_obs_.rows() != obs.rows) wide_obs_.setZero(obs.rows, ds + l);
  for (int64_t r = 0; r < obs.rows; ++r)
    std::copy_n(&z(r, 0), l, std::copy_n(obs.Row(r), ds, &wide_obs_(r, 0)));
  sac_->Act(nn::View(wide_obs_), obs.rows, mode, rngs, actions);
}

void PearlLearner::Explore(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) {
  ActWithZ(obs, collect_z_, ActionMode::kSampled, rngs, actions);
}

void PearlLearner::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                       std::span<Rng> rngs, nn::MatrixView actions) {
  if (rows_per_learner != 1)
    throw Error("pearl: evaluation needs the carry_context protocol (one env per task)");
  ActWithZ(obs, eval_z_, mode, rngs, actions);
}

void PearlLearner::ResetContext(int num_envs) {
  eval_rng_.clear();
  for (int e = 0; e < num_envs; ++e) eval_rng_.push_back(PearlStream(dims_.seed, kEval, e));
  eval_context_.assign(num_envs, {});
  eval_episodes_.assign(num_envs, 0);
  eval_z_.setZero(num_envs, config_.latent);
  for (int e = 0; e < num_envs; ++e)
    for (int j = 0; j < config_.latent; ++j)
      eval_z_(e, j) = static_cast<float>(eval_rng_[e].Normal());
}

void PearlLearner::ObserveContext(const StepRows& s) {
  const int ds = s.obs_dim, da = s.act_dim, cd = context_dim();
  for (int e = 0; e < s.num_envs; ++e) {
    std::vector<float>& c = eval_context_[e];
    const size_t at = c.size();
    c.resize(at + cd);
    float* out = c.data() + at;
    out = std::copy_n(s.obs.data() + static_cast<size_t>(e) * ds, ds, out);
    out = std::copy_n(s.action.data() + static_cast<size_t>(e) * da, da, out);
    *out++ = s.reward[e];
    if (config_.next_obs_in_context)
      std::copy_n(s.next_obs.data() + static_cast<size_t>(e) * ds, ds, out);
    if (!(s.terminated[e] || s.truncated[e])) continue;
    if (++eval_episodes_[e] < config_.exp_episodes) continue;
    InferOne(c.data(), static_cast<int64_t>(c.size() / cd), eval_rng_[e], &eval_z_(e, 0));
  }
}

// ---- files ----
// Checkpoint: <group>/sac/ (the SAC learner's), <group>/nn/encoder (with Adam),
// <group>/rng/{task,context,batch,z,collect} (5 x 4).

void PearlLearner::Save(h5::File& f, const std::string& g) const {
  sac_->Save(f, g + "/sac");
  const std::vector<storage::CheckpointEntry> e = {
      {g + "/nn/encoder", const_cast<nn::ParamSet*>(&encoder_params_), encoder_adam_.get()}};
  storage::WriteCheckpointEntries(f, e);  // the entry only read
  const std::vector<Rng> rngs = {task_rng_, context_rng_, batch_rng_, z_rng_, collect_rng_};
  WriteVector(f, g + "/rng/streams", PackStates(rngs), {rngs.size(), 4});
}

void PearlLearner::Load(const h5::File& f, const std::string& g) {
  std::vector<Rng> rngs(5);
  const auto states = ReadVector<uint64_t>(f, g + "/rng/streams", {5, 4});
  sac_->Load(f, g + "/sac");
  const std::vector<storage::CheckpointEntry> e = {
      {g + "/nn/encoder", &encoder_params_, encoder_adam_.get()}};
  storage::ReadCheckpointEntries(f, e);
  UnpackStates(states, rngs);
  task_rng_ = rngs[0];
  context_rng_ = rngs[1];
  batch_rng_ = rngs[2];
  z_rng_ = rngs[3];
  collect_rng_ = rngs[4];
}

void PearlLearner::SavePolicy(const std::string& path, const std::string& family,
                              const std::vector<double>& params) const {
  SaveLearnerPolicy(path, sac_->networks().actor_params,
                    {"pearl-sac-tanh-gaussian", 1, dims_.obs_dim + config_.latent, dims_.act_dim,
                     sac_->actor_hidden(), family, params});
}

void PearlLearner::SaveEncoder(const std::string& path) const {
  const std::vector<storage::CheckpointEntry> e = {
      {"encoder", const_cast<nn::ParamSet*>(&encoder_params_), nullptr}};
  storage::SaveCheckpoint(path, e);
}

}  // namespace apb::rl
