#include "rl/algos/maml.h"

#include "rl/algos/maml_rows.h"

#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "common/error.h"
#include "nn/diag_gaussian.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "rl/returns.h"
#include "sim/registry.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;
constexpr uint64_t kInitStream = 0x3a31'0000;
constexpr uint64_t kFirstTasksStream = 0x3a31'7a5c;
constexpr int kStatsWidth = 4;  // MamlIterationStats in a checkpoint row
constexpr const char* kPolicyKind = "maml-diag-gaussian";
constexpr const char* kMetaTrainingAttribute = "maml_meta_training";

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

void Reserve(nn::RowMatrix& m, int64_t rows, int64_t cols) {
  if (m.rows() < rows || m.cols() != cols) m.setZero(rows, cols);
}

// The policy of `config` for a family's observation and action sizes.
MamlPolicyShape PolicyShape(const MamlConfig& config, int obs_dim, int act_dim) {
  return {.obs_dim = obs_dim, .act_dim = act_dim,
          .context_dim = config.variant == "cavia" ? config.context_dim : 0,
          .hidden = config.hidden,
          .activation = config.activation == "relu" ? nn::Activation::kRelu
                                                    : nn::Activation::kTanh};
}

}  // namespace

MamlLearner::MamlLearner(const MamlConfig& config, const LearnerDims& dims, int envs_per_learner,
                         Mode mode)
    : config_(config), dims_(dims), envs_per_learner_(envs_per_learner), mode_(mode) {
  ValidateFields(config_, "maml");
  const bool cavia = config_.variant == "cavia";
  policy_ = std::make_unique<MamlPolicy>(PolicyShape(config_, dims_.obs_dim, dims_.act_dim));
  Rng init(dims_.seed, kInitStream);
  policy_->Init(init, static_cast<float>(config_.init_std));
  using P = PolicyPart;
  if (config_.variant == "maml") inner_mask_ = policy_->Mask({P::kBody, P::kHead, P::kLogStd});
  else if (cavia) inner_mask_ = policy_->Mask({P::kContext});
  else if (config_.anil_log_std) inner_mask_ = policy_->Mask({P::kHead, P::kLogStd});
  else inner_mask_ = policy_->Mask({P::kHead});
  outer_mask_ = policy_->Mask({P::kBody, P::kHead, P::kLogStd});
  step_ = {policy_.get(), inner_mask_, config_.inner_lr, config_.first_order};
  const int k = dims_.num_learners;
  const int64_t p = policy_->size();
  adapted_.resize(k * p);
  task_out_.resize(k * p);
  SetTheta(policy_->params().values());
  train_ = std::make_unique<TaskRows>();
  valid_ = std::make_unique<TaskRows>();
  for (TaskRows* d : {train_.get(), valid_.get()})
    d->baselines.assign(k, LinearBaseline(dims_.obs_dim, config_.baseline_reg));
  scratch_ = std::make_unique<tbb::enumerable_thread_specific<Scratch>>();
}

MamlLearner::~MamlLearner() = default;

void MamlLearner::SetTheta(std::span<const float> theta) {
  const std::span<float> x = policy_->params().values();
  if (theta.size() != x.size()) throw Error("maml: a parameter vector of the wrong size");
  for (size_t i = 0; i < x.size(); ++i) x[i] = theta[i] * outer_mask_[i];  // φ = 0
  for (int k = 0; k < dims_.num_learners; ++k)
    std::copy(x.begin(), x.end(), adapted_.begin() + k * x.size());
}

std::span<const float> MamlLearner::adapted(int task) const {
  const size_t p = policy_->size();
  return {adapted_.data() + task * p, p};
}

// ---- acting ----

void MamlLearner::Forward(int task, std::span<const float> x, nn::ConstMatrixView obs,
                          int64_t r0, int64_t n) {
  MamlPolicyWorkspace& ws = scratch_->local().inner.ws;
  policy_->Forward(x, {obs.Row(r0), n, obs.cols}, ws);
  const int da = dims_.act_dim;
  std::copy_n(policy_->Mean(ws).data, n * da, mean_.data() + r0 * da);
  std::copy_n(policy_->LogStd(x).data, da, log_std_.data() + task * da);
}

void MamlLearner::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                      std::span<Rng> rngs, nn::MatrixView actions) {
  const auto start = Clock::now();
  const int k = dims_.num_learners, da = dims_.act_dim;
  const int64_t rows = obs.rows;
  Reserve(mean_, rows, da);
  Reserve(log_std_, k, da);
  const bool own = mode_ == Mode::kAdapt || phase_ == 1;
  tbb::parallel_for(0, k, [&](int task) {
    Forward(task, own ? adapted(task) : theta(), obs, task * rows_per_learner, rows_per_learner);
  });
  const nn::DiagGaussian g{nn::TopRows(mean_, rows), nn::TopRows(log_std_, k)};
  if (mode == ActionMode::kDeterministic) {
    std::copy_n(g.mean.data, rows * da, actions.data);
  } else {
    Reserve(eps_, rows, da);
    nn::SampleStandardNormal(rngs, nn::TopRows(eps_, rows));
    nn::GaussianSample(g, nn::TopRows(eps_, rows), actions);
  }
  const float inv = static_cast<float>(1.0 / config_.action_scale);
  if (config_.action_scale != 1.0)
    for (int64_t i = 0; i < rows * da; ++i) actions.data[i] *= inv;
  act_s_ += Since(start);
}

void MamlLearner::Sample(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions,
                         std::span<float> log_prob) {
  Act(obs, envs_per_learner_, ActionMode::kSampled, rngs, actions);
  // the behaviour log-probabilities (the loop keeps them; this learner recomputes its own)
  const int64_t rows = obs.rows;
  nn::RowMatrix& a = eps_;  // the noise is spent: reuse it for the policy's actions
  for (int64_t i = 0; i < rows * dims_.act_dim; ++i)
    a.data()[i] = static_cast<float>(actions.data[i] * config_.action_scale);
  nn::GaussianLogProb({nn::TopRows(mean_, rows), nn::TopRows(log_std_, dims_.num_learners)},
                      nn::TopRows(a, rows), {log_prob.data(), rows, 1});
}

// ---- rollouts to advantages ----

void MamlLearner::Process(const RolloutStore& rollout, TaskRows& d, double* mean_return) {
  const RolloutShape s = rollout.shape();
  const int k = dims_.num_learners, ds = dims_.obs_dim, da = dims_.act_dim;
  const int64_t rows = s.rows(), e = envs_per_learner_, per = rows / k;
  d.per = per;
  d.t_ro.assign(rows, 0);
  int complete = 0;
  for (const EpisodeSpan& ep : rollout.Episodes()) {
    for (int64_t i = 0; i < ep.length; ++i) d.t_ro[(ep.first_step + i) * s.num_envs + ep.env] = i;
    complete += ep.complete;
  }
  d.ret_ro.resize(rows);
  DiscountedReturns(s, rollout.reward(), rollout.terminated(), rollout.truncated(), {},
                    config_.discount, d.ret_ro);
  d.order.resize(rows);
  for (int l = 0; l < k; ++l)
    for (int64_t t = 0; t < s.steps; ++t)
      for (int64_t j = 0; j < e; ++j) d.order[(l * s.steps + t) * e + j] = t * s.num_envs + l * e + j;
  Reserve(d.obs, rows, ds);
  Reserve(d.next_obs, rows, ds);
  Reserve(d.act, rows, da);
  for (auto* v : {&d.ret, &d.value, &d.next_value, &d.adv, &d.w}) v->resize(rows);
  d.t.resize(rows);
  d.next_t.resize(rows);
  for (int64_t i = 0; i < rows; ++i) {
    const int64_t src = d.order[i];
    std::copy_n(rollout.obs().data() + src * ds, ds, d.obs.data() + i * ds);
    std::copy_n(rollout.next_obs().data() + src * ds, ds, d.next_obs.data() + i * ds);
    for (int j = 0; j < da; ++j)
      d.act(i, j) = static_cast<float>(rollout.action()[src * da + j] * config_.action_scale);
    d.t[i] = d.t_ro[src];
    d.next_t[i] = d.t_ro[src] + 1;
    d.ret[i] = d.ret_ro[src];
  }
  tbb::parallel_for(0, k, [&](int l) {
    const int64_t r0 = l * per;
    const nn::ConstMatrixView obs{d.obs.data() + r0 * ds, per, ds};
    const nn::ConstMatrixView next{d.next_obs.data() + r0 * ds, per, ds};
    LinearBaseline& b = d.baselines[l];
    b.Fit(obs, {d.t.data() + r0, size_t(per)}, {d.ret.data() + r0, size_t(per)});
    b.Predict(obs, {d.t.data() + r0, size_t(per)}, {d.value.data() + r0, size_t(per)});
    b.Predict(next, {d.next_t.data() + r0, size_t(per)}, {d.next_value.data() + r0, size_t(per)});
  });
  for (auto* v : {&d.value_ro, &d.next_ro, &d.adv_ro, &d.gae_ret_ro}) v->resize(rows);
  for (int64_t i = 0; i < rows; ++i) {
    const int64_t src = d.order[i];
    d.value_ro[src] = d.value[i];
    // the reference ends the value at an episode's end (no bootstrap, as its fit targets)
    const bool done = rollout.terminated()[src] || rollout.truncated()[src];
    d.next_ro[src] = done ? 0.0f : d.next_value[i];
  }
  Gae(s, rollout.reward(), d.value_ro, d.next_ro, rollout.terminated(), rollout.truncated(),
      config_.discount, config_.gae_lambda, d.adv_ro, d.gae_ret_ro);
  for (int64_t i = 0; i < rows; ++i) d.adv[i] = d.adv_ro[d.order[i]];
  for (int l = 0; l < k; ++l) {
    const std::span<float> a(d.adv.data() + l * per, per);
    NormalizeInPlace(a);
    for (int64_t i = 0; i < per; ++i) d.w[l * per + i] = a[i] / static_cast<float>(per);
  }
  double total = 0.0;
  for (float r : rollout.reward()) total += r;
  *mean_return = total / std::max(complete, 1);
}

PgBatch MamlLearner::Batch(const TaskRows& d, int task) const {
  const int64_t r0 = task * d.per;
  return {{d.obs.data() + r0 * dims_.obs_dim, d.per, dims_.obs_dim},
          {d.act.data() + r0 * dims_.act_dim, d.per, dims_.act_dim},
          {d.w.data() + r0, static_cast<size_t>(d.per)}};
}

// ---- the meta-iteration ----

void MamlLearner::InnerSteps(std::span<const float> x0, bool per_task_x0) {
  const size_t p = policy_->size();
  tbb::parallel_for(0, dims_.num_learners, [&](int k) {
    const std::span<float> out(adapted_.data() + k * p, p);
    Adapt(step_, per_task_x0 ? std::span<const float>(out) : x0, Batch(*train_, k),
          scratch_->local().inner, out);
  });
}

// The old policy of the surrogate and the KL: π_θ'_k on the validation rows.
void MamlLearner::OldPolicy() {
  const int k = dims_.num_learners, da = dims_.act_dim;
  const int64_t per = valid_->per;
  old_log_prob_.resize(k * per);
  Reserve(old_mean_, k * per, da);
  Reserve(old_log_std_, k, da);
  tbb::parallel_for(0, k, [&](int task) {
    MamlPolicyWorkspace& ws = scratch_->local().inner.ws;
    const PgBatch b = Batch(*valid_, task);
    policy_->LogProb(adapted(task), b.obs, b.action, ws, {old_log_prob_.data() + task * per, size_t(per)});
    std::copy_n(policy_->Mean(ws).data, per * da, old_mean_.data() + task * per * da);
    std::copy_n(policy_->LogStd(adapted(task)).data, da, old_log_std_.data() + task * da);
  });
}

double MamlLearner::UpdateWithRollouts(const RolloutStore& rollout, RolloutSource& more) {
  if (mode_ == Mode::kAdapt) return Update(rollout);
  MamlIterationStats stats;
  auto t0 = Clock::now();
  Process(rollout, *train_, &stats.pre_return);
  baseline_s_ += Since(t0);
  t0 = Clock::now();
  InnerSteps(theta(), false);
  inner_s_ += Since(t0);
  phase_ = 1;
  const RolloutStore& post = more.CollectAgain();
  phase_ = 0;
  t0 = Clock::now();
  Process(post, *valid_, &stats.post_return);
  baseline_s_ += Since(t0);
  t0 = Clock::now();
  OldPolicy();
  const TrpoResult r = OuterStep();
  trpo_s_ += Since(t0);
  stats.kl = r.kl;
  stats.line_search_tries = r.tries;
  history_.push_back(stats);
  return r.loss;
}

double MamlLearner::Update(const RolloutStore& rollout) {
  if (mode_ != Mode::kAdapt)
    throw Error("maml: meta-training needs the on-policy loop's second rollout");
  MamlIterationStats stats;
  auto t0 = Clock::now();
  Process(rollout, *train_, &stats.pre_return);
  baseline_s_ += Since(t0);
  t0 = Clock::now();
  InnerSteps({}, true);
  inner_s_ += Since(t0);
  history_.push_back(stats);
  return stats.pre_return;
}

double MamlLearner::LearningSeconds() const { return baseline_s_ + inner_s_ + trpo_s_ + act_s_; }

std::string MamlLearner::LearningStages() const {
  char line[160];
  std::snprintf(line, sizeof line, "acting %.2f, baseline fit %.2f, inner step %.2f, trpo %.2f",
                act_s_, baseline_s_, inner_s_, trpo_s_);
  return line;
}

// ---- files ----
// Checkpoint: <group>/nn/policy (θ), <group>/adapted (K x P), <group>/history (n x 4).

void MamlLearner::Save(h5::File& f, const std::string& g) const {
  auto& self = const_cast<MamlLearner&>(*this);  // the entry only reads
  const storage::CheckpointEntry entries[] = {{g + "/nn/policy", &self.policy_->params(), nullptr}};
  storage::WriteCheckpointEntries(f, entries);
  WriteVector(f, g + "/adapted", adapted_,
              {static_cast<hsize_t>(dims_.num_learners), static_cast<hsize_t>(policy_->size())});
  std::vector<double> h;
  for (const MamlIterationStats& s : history_)
    h.insert(h.end(), {s.pre_return, s.post_return, s.kl, double(s.line_search_tries)});
  WriteVector(f, g + "/history", h, {history_.size(), kStatsWidth});
}

void MamlLearner::Load(const h5::File& f, const std::string& g) {
  const storage::CheckpointEntry entries[] = {{g + "/nn/policy", &policy_->params(), nullptr}};
  storage::ReadCheckpointEntries(f, entries);
  adapted_ = ReadVector<float>(
      f, g + "/adapted",
      {static_cast<hsize_t>(dims_.num_learners), static_cast<hsize_t>(policy_->size())});
  const h5::Shape shape = f.DatasetShape(g + "/history");
  if (shape.size() != 2 || shape[1] != kStatsWidth) f.Fail(g + "/history", "not (n x 4)");
  const std::vector<double> h = ReadVector<double>(f, g + "/history", shape);
  history_.clear();
  for (size_t i = 0; i < shape[0]; ++i)
    history_.push_back({h[i * 4], h[i * 4 + 1], h[i * 4 + 2], static_cast<int>(h[i * 4 + 3])});
}

void MamlLearner::SavePolicy(const std::string& path, const std::string& family,
                             const std::vector<double>& params) const {
  auto record = [&](h5::File& f) {
    if (!meta_training_record_.empty())
      f.WriteAttribute("/", kMetaTrainingAttribute, meta_training_record_);
  };
  SaveLearnerPolicy(path, policy_->params(),
                    {kPolicyKind, 1, dims_.obs_dim, dims_.act_dim, config_.hidden, family, params},
                    record);
}

std::unique_ptr<OnPolicyLoop> MakeMamlLoop(const MamlRunConfig& config) {
  OnPolicyConfig loop = config.loop;
  if (config.meta_batch > 0) {  // the first meta-batch; later ones the loop resamples
    Rng rng(loop.seed, kFirstTasksStream);
    loop.params = sim::GetFamily(loop.family).SampleTrainParams(config.meta_batch, rng);
  }
  if (!loop.reset_each_iteration)
    throw Error("maml: reset_each_iteration must be true (whole episodes from step 0)");
  if (loop.steps % (2 * loop.rollout_steps) != 0)
    throw Error("maml: steps (" + std::to_string(loop.steps) +
                ") must be a multiple of 2 x rollout_steps (" +
                std::to_string(2 * loop.rollout_steps) + "): two rollouts per meta-iteration");
  auto learner = std::make_unique<MamlLearner>(config.learner, LearnerDimsFor(loop),
                                               loop.envs_per_learner);
  learner->set_meta_training_record(MetaTrainingToml(config));
  return std::make_unique<OnPolicyLoop>(loop, std::move(learner));
}

std::string MetaTrainingToml(MamlRunConfig config) {
  config.test = MamlTestConfig{};
  config.loop.num_threads = 0;
  return ConfigToToml(config, "the settings of an apb maml meta-training");
}

std::string RecordedMetaTraining(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  return f.HasAttribute("/", kMetaTrainingAttribute)
             ? f.ReadStringAttribute("/", kMetaTrainingAttribute)
             : "";
}

std::vector<float> LoadMamlTheta(const std::string& path, const MamlRunConfig& config) {
  // The attributes read one by one: its task_params are a meta-batch's tasks for one θ, which
  // ReadLearnerPolicyInfo refuses (it expects one task per learner).
  const auto [obs_dim, act_dim] = sim::FamilyDims(config.loop.family);
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    if (!f.HasAttribute("/", "policy_kind"))
      f.Fail("/", "no attribute 'policy_kind': not a policy file of apb maml");
    const std::string kind = f.ReadStringAttribute("/", "policy_kind");
    if (kind != kPolicyKind)
      f.Fail("/", "a '" + kind + "' policy, not apb maml's '" + kPolicyKind + "'");
    if (f.ReadIntAttribute("/", "policy_obs_dim") != obs_dim ||
        f.ReadIntAttribute("/", "policy_act_dim") != act_dim)
      f.Fail("/", "its observation or action size is not " + config.loop.family + "'s");
  }
  MamlPolicy policy(PolicyShape(config.learner, obs_dim, act_dim));
  const storage::CheckpointEntry entries[] = {{"actor", &policy.params(), nullptr}};
  storage::LoadCheckpoint(path, entries);
  const std::span<const float> theta = policy.params().values();
  return {theta.begin(), theta.end()};
}

}  // namespace apb::rl
