#include "rl/algos/pearl.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "common/error.h"
#include "common/lap_timer.h"
#include "nn/diag_gaussian.h"
#include "rl/algos/network_dims.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

constexpr const char* kPolicyKind = "pearl-sac-tanh-gaussian";
constexpr const char* kMetaTrainingAttribute = "pearl_meta_training";
constexpr const char* kEnvStepsAttribute = "env_steps";

enum Stream : uint64_t {
  kInit = 1, kTask = 2, kContext = 3, kBatch = 4, kZ = 5, kActor = 6, kEval = 7
};
Rng PearlStream(uint64_t seed, Stream purpose, int index = 0) {
  return Rng(seed, 0x9ea1'0000'0000ULL + (static_cast<uint64_t>(purpose) << 24) + index);
}
// The streams of meta-batch slot `slot` of update `update`: numbered by the slot, not by the
// rank that computes it.
Rng SlotStream(uint64_t seed, Stream purpose, int64_t update, int meta_batch, int slot) {
  const uint64_t draw = static_cast<uint64_t>(update) * meta_batch + slot;  // < 2^40
  return Rng(seed, (uint64_t{0x9ea2} << 48) + (static_cast<uint64_t>(purpose) << 40) + draw);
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
      own_comm_(dims.comm == nullptr ? dist::MakeLocalCommunicator() : nullptr),
      comm_(dims.comm == nullptr ? own_comm_.get() : dims.comm),
      task_rng_(PearlStream(dims.seed, kTask)),
      narrow_(config.meta_batch, sac.batch_size, dims.obs_dim, dims.act_dim),
      wide_(1, config.meta_batch * sac.batch_size, dims.obs_dim + config.latent, dims.act_dim) {
  ValidateFields(config_, "pearl");
  ValidateFields(sac_config_, "sac");
  if (!sac_config_.value_network) throw Error("pearl: sac.value_network must be true (SAC v1)");
  if (dims.num_train_tasks < 1) throw Error("pearl: needs at least one training task");
  if (comm_->size() > dims.num_train_tasks)
    throw Error("pearl: " + std::to_string(comm_->size()) + " MPI ranks for " +
                std::to_string(dims.num_train_tasks) +
                " training tasks; run at most one rank per training task");
  block_ = comm_->BlockOf(dims.num_train_tasks);
  slot_task_.resize(config_.meta_batch);
  starts_.resize(comm_->size() + 1);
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
  const int64_t part = std::max(sac_->CriticPartSize() + encoder_params_.size(),
                                sac_->ActorPartSize());
  parts_.resize(config_.meta_batch * part);
  summed_.resize(part);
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

int PearlLearner::SampleMetaBatch(const MultiTaskReplay& rl, const MultiTaskReplay& enc) {
  const int b = sac_config_.batch_size, ds = dims_.obs_dim, da = dims_.act_dim;
  const int tasks = dims_.num_train_tasks, ranks = comm_->size(), mb = config_.meta_batch;
  APB_CHECK(rl.num_tasks() == block_.size() && enc.num_tasks() == block_.size());
  for (int& task : slot_task_) task = static_cast<int>(task_rng_.Below(tasks));
  // sorted, each rank's slots are contiguous (the loss is a mean over slots: order is free)
  std::sort(slot_task_.begin(), slot_task_.end());
  for (int r = 0; r < ranks; ++r)
    starts_[r] = std::lower_bound(slot_task_.begin(), slot_task_.end(),
                                  dist::BlockOfRank(r, ranks, tasks).lo) - slot_task_.begin();
  starts_[ranks] = mb;
  const int first = static_cast<int>(starts_[comm_->rank()]);
  const int slots = static_cast<int>(starts_[comm_->rank() + 1]) - first;
  z_streams_.clear();
  actor_streams_.clear();
  for (int j = 0; j < slots; ++j) {
    const int k = first + j, task = slot_task_[k];
    const ReplayBuffer& rl_task = rl.task(task - static_cast<int>(block_.lo));
    Rng context = SlotStream(dims_.seed, kContext, updates_, mb, k);
    Rng batch = SlotStream(dims_.seed, kBatch, updates_, mb, k);
    z_streams_.push_back(SlotStream(dims_.seed, kZ, updates_, mb, k));
    actor_streams_.push_back(SlotStream(dims_.seed, kActor, updates_, mb, k));
    CopyContext(enc.task(task - static_cast<int>(block_.lo)), config_.embedding_batch, context,
                context_.data() + offsets_[j] * context_dim());
    const size_t r0 = static_cast<size_t>(j) * b;
    if (rl_task.size() == 0) throw Error("pearl: training task " + std::to_string(task) +
                                         " has no transitions (initial_steps = 0?)");
    rl_task.Sample(b, batch, narrow_.obs.data() + r0 * ds, narrow_.action.data() + r0 * da,
                   narrow_.reward.data() + r0, narrow_.next_obs.data() + r0 * ds,
                   narrow_.not_terminated.data() + r0);
  }
  return slots;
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
  const int slots = SampleMetaBatch(rl, enc);
  const int64_t b = sac_config_.batch_size, rows = slots * b;
  const int ds = dims_.obs_dim, l = config_.latent;
  if (slots > 0) {
    const int64_t ctx_rows = offsets_[slots];
    encoder_->Infer(nn::TopRows(context_, ctx_rows), std::span(offsets_).first(slots + 1),
                    train_cache_);
    encoder_->SampleZ(z_streams_, train_cache_);
  }
  // [s | z] and [s' | z], z of the row's slot
  const nn::ConstMatrixView z = encoder_->Z(train_cache_);
  for (int64_t r = 0; r < rows; ++r) {
    const float* zr = z.Row(r / b);
    float* o = wide_.obs.data() + r * (ds + l);
    float* no = wide_.next_obs.data() + r * (ds + l);
    std::copy_n(zr, l, std::copy_n(narrow_.obs.data() + r * ds, ds, o));
    std::copy_n(zr, l, std::copy_n(narrow_.next_obs.data() + r * ds, ds, no));
  }
  std::copy_n(narrow_.action.begin(), rows * dims_.act_dim, wide_.action.begin());
  std::copy_n(narrow_.reward.begin(), rows, wide_.reward.begin());
  std::copy_n(narrow_.not_terminated.begin(), rows, wide_.not_terminated.begin());
  timer.Lap(&encoder_seconds_);
  const double loss = EncoderAndCriticStep(slots);
  ActorStep(slots);
  ++updates_;
  return loss;
}

// The critic's and the encoder's per-slot gradients (part: [critic | encoder]), summed over
// every rank's slots on the tree, then their Adam steps. The loss and the KL (reported, and
// the objective of the gradient tests) are summed in double in slot order on rank 0 and
// broadcast.
double PearlLearner::EncoderAndCriticStep(int slots) {
  const int64_t b = sac_config_.batch_size, rows = slots * b;
  const int64_t critic = sac_->CriticPartSize(), encoder = encoder_params_.size();
  const int64_t part = critic + encoder;
  LapTimer timer;
  double sac_seconds = 0.0;  // the SAC learner times its own stages
  std::vector<double>& terms = slot_terms_;  // (slots x 2) squared errors, KL
  terms.assign(2 * slots, 0.0);
  if (slots > 0) {
    sac_->CriticPartGrads(wide_, rows, b, parts_.data(), part, nn::TopRows(d_obs_, rows));
    timer.Lap(&sac_seconds);
    SumZGradients(nn::TopRows(d_obs_, rows), b, dims_.obs_dim, nn::TopRows(d_z_, slots));
    encoder_->BackwardByTask(nn::TopRows(context_, offsets_[slots]), nn::TopRows(d_z_, slots),
                             static_cast<float>(config_.kl_lambda), train_cache_,
                             parts_.data() + critic, part);
    const nn::ConstMatrixView kl = encoder_->Kl(train_cache_);
    for (int j = 0; j < slots; ++j) {
      terms[2 * j] = sac_->SquaredErrors(j * b, b);
      terms[2 * j + 1] = kl.Row(j)[0];
    }
    timer.Lap(&encoder_seconds_);
  }
  const std::span<float> sum = std::span(summed_).first(part);
  comm_->TreeSumAllRanges(std::span(parts_).first(slots * part), part, starts_, sum);
  const std::vector<double> all = comm_->GatherToRoot(std::span<const double>(terms));
  double totals[2] = {0.0, 0.0};
  for (size_t i = 0; i < all.size(); ++i) totals[i % 2] += all[i];
  comm_->Broadcast(std::as_writable_bytes(std::span(totals)));
  timer.Lap(&reduce_seconds_);
  sac_->ApplyCriticParts(sum.first(critic));
  timer.Lap(&sac_seconds);
  const std::span<const float> encoder_sum = sum.subspan(critic, encoder);
  std::copy(encoder_sum.begin(), encoder_sum.end(), encoder_params_.grads().begin());
  encoder_adam_->Step(encoder_params_);
  last_kl_ = totals[1];
  timer.Lap(&encoder_seconds_);
  return totals[0] / (static_cast<double>(b) * config_.meta_batch);
}

void PearlLearner::ActorStep(int slots) {
  const int64_t b = sac_config_.batch_size, part = sac_->ActorPartSize();
  LapTimer timer;
  double sac_seconds = 0.0;  // the SAC learner times its own stages
  if (slots > 0) sac_->ActorPartGrads(wide_, slots * b, b, actor_streams_, parts_.data(), part);
  timer.Lap(&sac_seconds);
  const std::span<float> sum = std::span(summed_).first(part);
  comm_->TreeSumAllRanges(std::span(parts_).first(slots * part), part, starts_, sum);
  timer.Lap(&reduce_seconds_);
  sac_->ApplyActorParts(sum);
}

std::string PearlLearner::LearningStages() const {
  char line[240];
  std::snprintf(line, sizeof line, "%s, meta-batch and encoder %.2f, reduce %.2f",
                sac_->LearningStages().c_str(), encoder_seconds_, reduce_seconds_);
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

void PearlLearner::SetPriorZ(int env, int num_envs, Rng& rng) {
  if (collect_z_.rows() != num_envs) collect_z_.setZero(num_envs, config_.latent);
  for (int j = 0; j < config_.latent; ++j) collect_z_(env, j) = static_cast<float>(rng.Normal());
}

void PearlLearner::SetPosteriorZ(int env, int num_envs, const ReplayBuffer& encoder_buffer,
                                 Rng& rng) {
  if (collect_z_.rows() != num_envs) collect_z_.setZero(num_envs, config_.latent);
  CopyContext(encoder_buffer, config_.embedding_batch, rng, act_context_.data());
  InferOne(act_context_.data(), config_.embedding_batch, rng, &collect_z_(env, 0));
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
// <group>/rng/task (4), <group>/updates (1; numbers the slots' streams).

void PearlLearner::Save(h5::File& f, const std::string& g) const {
  sac_->Save(f, g + "/sac");
  const std::vector<storage::CheckpointEntry> e = {
      {g + "/nn/encoder", const_cast<nn::ParamSet*>(&encoder_params_), encoder_adam_.get()}};
  storage::WriteCheckpointEntries(f, e);  // the entry only read
  WriteVector(f, g + "/rng/task", PackStates(std::span<const Rng>(&task_rng_, 1)));
  WriteVector(f, g + "/updates", std::vector<int64_t>{updates_});
}

void PearlLearner::Load(const h5::File& f, const std::string& g) {
  const auto task = ReadVector<uint64_t>(f, g + "/rng/task", {4});
  const int64_t updates = ReadVector<int64_t>(f, g + "/updates", {1})[0];
  if (updates < 0) f.Fail(g + "/updates", "negative (corrupt data)");
  sac_->Load(f, g + "/sac");
  const std::vector<storage::CheckpointEntry> e = {
      {g + "/nn/encoder", &encoder_params_, encoder_adam_.get()}};
  storage::ReadCheckpointEntries(f, e);
  UnpackStates(task, std::span<Rng>(&task_rng_, 1));
  updates_ = updates;
}

void PearlLearner::SavePolicy(const std::string& path, const std::string& family,
                              const std::vector<double>& params, const std::string& meta_training,
                              int64_t env_steps) const {
  auto more = [&](h5::File& f) {
    const storage::CheckpointEntry e[] = {
        {"encoder", const_cast<nn::ParamSet*>(&encoder_params_), nullptr}};  // only read
    storage::WriteCheckpointEntries(f, e);
    f.WriteAttribute("/", kMetaTrainingAttribute, meta_training);
    f.WriteAttribute("/", kEnvStepsAttribute, std::to_string(env_steps));
  };
  SaveLearnerPolicy(path, sac_->networks().actor_params,
                    {kPolicyKind, 1, dims_.obs_dim + config_.latent, dims_.act_dim,
                     sac_->actor_hidden(), family, params},
                    more);
}

std::string PearlLearner::RecordedMetaTraining(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  if (!f.HasAttribute("/", kMetaTrainingAttribute))
    f.Fail("/", std::string("no attribute '") + kMetaTrainingAttribute +
                    "': not a policy file of apb pearl, or one written before they recorded "
                    "their meta-training");
  return f.ReadStringAttribute("/", kMetaTrainingAttribute);
}

int64_t PearlLearner::LoadActing(const std::string& path) {
  int64_t env_steps = 0;
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    if (!f.HasAttribute("/", "policy_kind") ||
        f.ReadStringAttribute("/", "policy_kind") != kPolicyKind)
      f.Fail("/", std::string("not a policy file of apb pearl (policy_kind '") + kPolicyKind +
                      "')");
    if (!f.HasAttribute("/", kEnvStepsAttribute) || !f.Exists("encoder"))
      f.Fail("/", "no encoder or env_steps: written by an apb pearl before policy files held them");
    const std::string steps = f.ReadStringAttribute("/", kEnvStepsAttribute);
    char* end = nullptr;
    env_steps = std::strtoll(steps.c_str(), &end, 10);
    if (steps.empty() || *end != '\0' || env_steps < 0)
      f.Fail("/", "attribute env_steps '" + steps + "' is not a step count");
  }
  const storage::CheckpointEntry e[] = {{"actor", &sac_->networks().actor_params, nullptr},
                                        {"encoder", &encoder_params_, nullptr}};
  storage::LoadCheckpoint(path, e);
  return env_steps;
}

void PearlLearner::SaveEncoder(const std::string& path) const {
  const std::vector<storage::CheckpointEntry> e = {
      {"encoder", const_cast<nn::ParamSet*>(&encoder_params_), nullptr}};
  storage::SaveCheckpoint(path, e);
}

}  // namespace apb::rl
