#include "rl/algos/td3_learner.h"

#include <algorithm>
#include <cstdio>

#include "common/error.h"
#include "dist/communicator.h"
#include "rl/action_noise.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "rl/task_slices.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

// The adaptive rule's streams follow the loop's num_learners exploration streams (0xe791'0000
// + k), so that their numbering did not change when the loop and the learner were split.
constexpr uint64_t kAdaptStream = 0xe791'0000;
constexpr int kAdaptRows = 64;  // replay states per learner for Plappert's distance

Td3Config WithDims(Td3Config c, const LearnerDims& dims) {
  c.num_tasks = dims.num_learners;
  c.obs_dim = dims.obs_dim;
  c.act_dim = dims.act_dim;
  c.seed = dims.seed;
  c.first_task = dims.first_learner;
  c.total_tasks = dims.total_learners;
  c.comm = dims.comm;
  return c;
}

std::vector<uint8_t> FrozenFlags(const nn::ParamSet& p) {
  std::vector<uint8_t> frozen;
  for (const nn::GroupInfo& g : p.groups()) frozen.push_back(g.frozen ? 1 : 0);
  return frozen;
}

}  // namespace

Td3Learner::Td3Learner(const Td3LearnerConfig& config, const LearnerDims& dims)
    : config_(config) {
  ValidateFields(config_, "td3 learner");
  config_.td3 = WithDims(config_.td3, dims);
  td3_ = std::make_unique<Td3>(config_.td3);
  if (config_.explore == "param") {
    const int n = dims.num_learners;
    acting_ = std::make_unique<nn::ApbPolicy>(td3_->actor().config());
    nn::CopyParams(td3_->actor().params(), acting_->params());
    param_noise_ = std::make_unique<ParamNoise>(config_.param_noise, td3_->actor());
    acting_cache_ = acting_->MakeCache(n);
    adapt_batch_ = std::make_unique<StackedBatch>(n, kAdaptRows, dims.obs_dim, dims.act_dim);
    adapt_clean_cache_ = td3_->actor().MakeCache(adapt_batch_->rows());
    adapt_noisy_cache_ = acting_->MakeCache(adapt_batch_->rows());
    for (int k = 0; k < n; ++k)
      adapt_rng_.emplace_back(dims.seed, kAdaptStream + dims.total() + dims.first_learner + k);
  }
}

void Td3Learner::Start(std::span<Rng> explore_rngs) {
  if (!acting_) return;
  for (int k = 0; k < config_.td3.num_tasks; ++k)
    param_noise_->Perturb(k, td3_->actor(), explore_rngs[k], acting_.get());
}

void Td3Learner::Explore(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) {
  const int n = config_.td3.num_tasks, da = config_.td3.act_dim;
  if (acting_) {
    acting_->Forward(obs, 1, acting_cache_);
    const nn::ConstMatrixView a = acting_->Action(acting_cache_, n);
    std::copy_n(a.data, a.rows * a.cols, actions.data);
  } else {
    td3_->Act(obs, 1, actions);
    AddGaussianActionNoise(config_.expl_noise, 1.0, n, da, rngs,
                           {actions.data, static_cast<size_t>(n) * da});
  }
}

void Td3Learner::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                     std::span<Rng> rngs, nn::MatrixView actions) {
  td3_->Act(obs, rows_per_learner, actions);
  if (mode == ActionMode::kSampled) {
    AddGaussianActionNoise(config_.expl_noise, 1.0, static_cast<int>(actions.rows),
                           static_cast<int>(actions.cols), rngs,
                           {actions.data, static_cast<size_t>(actions.rows * actions.cols)});
  }
}

double Td3Learner::Update(const MultiTaskReplay& replay) {
  const double loss = td3_->Update(replay).critic_loss;
  if (acting_ && config_.param_noise.adaptive &&
      td3_->num_updates() % config_.param_noise.adapt_every == 0)
    AdaptParamNoise(replay);
  return loss;
}

// Plappert's rule: compare the clean and perturbed actions on states from the replay buffers.
void Td3Learner::AdaptParamNoise(const MultiTaskReplay& replay) {
  replay.SampleStacked(adapt_rng_, adapt_batch_.get());
  const nn::ConstMatrixView states{adapt_batch_->obs.data(), adapt_batch_->rows(),
                                   config_.td3.obs_dim};
  td3_->actor().Forward(states, adapt_batch_->batch, adapt_clean_cache_);
  acting_->Forward(states, adapt_batch_->batch, adapt_noisy_cache_);
  param_noise_->Adapt(td3_->actor().Action(adapt_clean_cache_, adapt_batch_->rows()),
                      acting_->Action(adapt_noisy_cache_, adapt_batch_->rows()),
                      adapt_batch_->batch);
}

void Td3Learner::OnEpisodeEnd(int k, int64_t episodes, Rng& rng) {
  const ResetConfig& reset = config_.reset;
  if (reset.every_episodes > 0 && episodes % reset.every_episodes == 0) {
    nn::ApbPolicy& actor = td3_->actor();
    ResetTaskGroup(reset, k, rng, &actor, &td3_->actor_adam());
    // the target restarts from the new parameters too
    const int group = GroupByName(actor.params(), reset.group);
    const auto src = actor.params().values();
    auto dst = td3_->actor_target().params().values();
    for (const SliceRange& r : TaskSlices(actor.params(), group, actor.config().num_tasks, k))
      std::copy_n(src.begin() + r.offset, r.size, dst.begin() + r.offset);
  }
}

void Td3Learner::OnEpisodeStart(int k, Rng& rng) {
  if (acting_) param_noise_->Perturb(k, td3_->actor(), rng, acting_.get());
}

void Td3Learner::PrepareActor(const std::function<void(nn::ApbPolicy&)>& change,
                              std::span<Rng> explore_rngs) {
  change(td3_->actor());
  nn::CopyParams(td3_->actor().params(), td3_->actor_target().params());
  Start(explore_rngs);
}

void Td3Learner::SavePolicy(const std::string& path, const std::string& family,
                            const std::vector<double>& params) const {
  const nn::ApbPolicy& actor = td3_->actor();
  dist::Communicator* comm = config_.td3.comm;
  if (comm == nullptr || comm->size() == 1) {
    rl::SavePolicy(path, actor, {actor.config(), family, params});
    return;
  }
  // Every rank calls this: the tasks' tensors (task-major) are gathered in rank order, which
  // is task order, into a policy of all tasks that rank 0 writes; a shared backbone is the
  // same on every rank.
  nn::ApbPolicyConfig all = actor.config();
  all.num_tasks = td3_->TotalTasks();
  std::unique_ptr<nn::ApbPolicy> whole;
  if (comm->rank() == 0) whole = std::make_unique<nn::ApbPolicy>(all);
  const nn::ParamSet& mine = actor.params();
  for (size_t i = 0; i < mine.tensors().size(); ++i) {
    const nn::TensorInfo& t = mine.tensors()[i];
    const std::span<const float> values(mine.Value(static_cast<int>(i)), t.size);
    const bool shared = all.shared_backbone && t.group == actor.backbone_group();
    const std::vector<float> gathered =
        shared ? std::vector<float>(values.begin(), values.end()) : comm->GatherToRoot(values);
    if (!whole) continue;
    const int j = whole->params().FindTensor(t.name);
    APB_CHECK(j >= 0 && whole->params().tensors()[j].size == static_cast<int64_t>(gathered.size()));
    std::copy(gathered.begin(), gathered.end(), whole->params().Value(j));
  }
  if (whole) rl::SavePolicy(path, *whole, {all, family, params});
}

std::string Td3Learner::LearningStages() const {
  const Td3Timing& t = td3_->timing();
  char line[160];
  std::snprintf(line, sizeof line, "sample %.2f, targets %.2f, critic %.2f, actor %.2f, polyak %.2f",
                t.sample, t.targets, t.critic, t.actor, t.polyak);
  return line;
}

// ---- checkpoint state ----
// <group>/nn/{actor,actor_target,critic,critic_target[,acting]}  nn checkpoint entries
// <group>/{num_updates (1), frozen (actor groups)}; <group>/rng/{sample,noise[,adapt]} (n x 4)
// <group>/param_noise_sigma (n), with explore = "param"

namespace {

std::vector<storage::CheckpointEntry> NetworkEntries(Td3& td3, nn::ApbPolicy* acting,
                                                const std::string& g) {
  // every tensor is stacked over the tasks but a shared backbone's
  const int backbone = td3.config().shared_backbone ? td3.actor().backbone_group() : -1;
  std::vector<storage::CheckpointEntry> entries = {
      {g + "/nn/actor", &td3.actor().params(), &td3.actor_adam(), true, backbone},
      {g + "/nn/actor_target", &td3.actor_target().params(), nullptr, true, backbone},
      {g + "/nn/critic", &td3.critic().params(), &td3.critic_adam(), true},
      {g + "/nn/critic_target", &td3.critic_target().params(), nullptr, true}};
  if (acting) entries.push_back({g + "/nn/acting", &acting->params(), nullptr, true, backbone});
  return entries;
}

}  // namespace

void Td3Learner::Save(h5::File& f, const std::string& g) const {
  Td3& td3 = const_cast<Td3&>(*td3_);  // the entries only read the networks
  storage::WriteCheckpointEntries(f, NetworkEntries(td3, acting_.get(), g));
  WriteVector(f, g + "/num_updates", std::vector<int64_t>{td3_->num_updates()});
  WriteVector(f, g + "/frozen", FrozenFlags(td3.actor().params()));
  const hsize_t n = config_.td3.num_tasks;
  WriteLearnerRows(f, g + "/rng/sample", PackStates(td3.sample_rngs()), {n, 4});
  WriteLearnerRows(f, g + "/rng/noise", PackStates(td3.noise_rngs()), {n, 4});
  if (param_noise_) {
    WriteLearnerRows(f, g + "/rng/adapt", PackStates(adapt_rng_), {n, 4});
    std::vector<double> sigma;
    for (size_t k = 0; k < n; ++k) sigma.push_back(param_noise_->sigma(static_cast<int>(k)));
    WriteLearnerRows(f, g + "/param_noise_sigma", sigma);
  }
}

void Td3Learner::Load(const h5::File& f, const std::string& g) {
  const hsize_t n = config_.td3.num_tasks;
  if (ReadVector<uint8_t>(f, g + "/frozen", {td3_->actor().params().groups().size()}) !=
      FrozenFlags(td3_->actor().params())) {
    f.Fail(g + "/frozen", "the actor's frozen parameter groups differ from this run's");
  }
  const int64_t num_updates = ReadVector<int64_t>(f, g + "/num_updates", {1})[0];
  if (num_updates < 0) f.Fail(g + "/num_updates", "negative (corrupt data)");
  const auto sample = ReadVector<uint64_t>(f, g + "/rng/sample", {n, 4});
  const auto noise = ReadVector<uint64_t>(f, g + "/rng/noise", {n, 4});
  std::vector<uint64_t> adapt;
  std::vector<double> sigma;
  if (param_noise_) {
    adapt = ReadVector<uint64_t>(f, g + "/rng/adapt", {n, 4});
    sigma = ReadVector<double>(f, g + "/param_noise_sigma", {n});
  }
  storage::ReadCheckpointEntries(f, NetworkEntries(*td3_, acting_.get(), g));
  UnpackStates(sample, td3_->sample_rngs());
  UnpackStates(noise, td3_->noise_rngs());
  td3_->set_num_updates(num_updates);
  if (param_noise_) {
    UnpackStates(adapt, adapt_rng_);
    for (hsize_t k = 0; k < n; ++k) param_noise_->set_sigma(static_cast<int>(k), sigma[k]);
  }
}

std::unique_ptr<OffPolicyLoop> MakeTd3Loop(const Td3RunConfig& config,
                                           dist::Communicator* comm) {
  auto learner = std::make_unique<Td3Learner>(config.learner, LearnerDimsFor(config.loop, comm));
  return std::make_unique<OffPolicyLoop>(config.loop, std::move(learner), comm);
}

}  // namespace apb::rl
