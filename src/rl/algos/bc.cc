#include "rl/algos/bc.h"

#include <chrono>

#include "common/error.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {

BcLearner::BcLearner(const BcConfig& config, std::shared_ptr<const storage::Dataset> demos,
                     std::unique_ptr<nn::ApbPolicy> policy)
    : config_(config), demos_(std::move(demos)), owned_(std::move(policy)),
      policy_(owned_.get()), actor_(*policy_), rng_(config.seed, 1) {
  Init();
}

BcLearner::BcLearner(const BcConfig& config, const storage::Dataset& demos,
                     nn::ApbPolicy* policy)
    : config_(config),
      demos_(std::shared_ptr<const storage::Dataset>(), &demos),  // not owned
      policy_(policy), actor_(*policy), rng_(config.seed, 1) {
  Init();
}

void BcLearner::Init() {
  config_.Validate();
  const int64_t ds = demos_->info.obs_dim, da = demos_->info.act_dim, b = config_.batch;
  if (demos_->size() == 0) throw Error("bc: the demonstrations are empty");
  if (policy_->config().obs_dim != ds || policy_->config().act_dim != da)
    throw Error("bc: the demonstrations' obs/act dims do not match the policy");
  nn::AdamConfig ac;
  ac.learning_rate = config_.learning_rate > 0.0f ? config_.learning_rate
                                                  : BcLearningRate(demos_->info.task_family);
  adam_ = std::make_unique<nn::Adam>(policy_->params(), ac);
  cache_ = policy_->MakeCache(b);
  obs_.setZero(b, ds);
  target_.setZero(b, da);
  d_action_.setZero(b, da);
}

BcLearner::~BcLearner() = default;

double BcLearner::Update() {
  const auto start = std::chrono::steady_clock::now();
  const storage::Dataset& d = *demos_;
  const int64_t ds = d.info.obs_dim, da = d.info.act_dim, n = d.size(), b = config_.batch;
  for (int64_t r = 0; r < b; ++r) {
    const int64_t i = static_cast<int64_t>(rng_.Below(n));
    std::copy_n(d.observations.data() + i * ds, ds, obs_.row(r).data());
    std::copy_n(d.actions.data() + i * da, da, target_.row(r).data());
  }
  policy_->Forward(nn::View(obs_), b, cache_);
  const nn::ConstMatrixView a = policy_->Action(cache_, b);
  double loss = 0.0;
  for (int64_t k = 0; k < b * da; ++k) {
    const float diff = a.data[k] - target_.data()[k];
    loss += double(diff) * diff;
    d_action_.data()[k] = 2.0f * diff / static_cast<float>(b);
  }
  policy_->params().ZeroGrad();
  policy_->Backward(nn::View(obs_), nn::View(d_action_), b, 1.0f, cache_);
  adam_->Step(policy_->params());
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return loss / b;
}

void ApbEvalPolicy::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                        std::span<Rng> rngs, nn::MatrixView actions) {
  if (obs.rows > cache_.capacity) cache_ = policy_.MakeCache(obs.rows);
  policy_.Forward(obs, obs.rows, cache_);  // one task: every row is the policy's
  const nn::ConstMatrixView a = policy_.Action(cache_, obs.rows);
  std::copy_n(a.data, a.rows * a.cols, actions.data);
}

// Checkpoint: <group>/nn/policy (with Adam), <group>/rng (4).
void BcLearner::Save(h5::File& f, const std::string& g) const {
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/policy", &policy_->params(), adam_.get()}};
  storage::WriteCheckpointEntries(f, entries);
  WriteVector(f, g + "/rng", PackStates(std::span<const Rng>(&rng_, 1)));
}

void BcLearner::Load(const h5::File& f, const std::string& g) {
  const auto rng = ReadVector<uint64_t>(f, g + "/rng", {4});
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/policy", &policy_->params(), adam_.get()}};
  storage::ReadCheckpointEntries(f, entries);
  UnpackStates(rng, std::span<Rng>(&rng_, 1));
}

void BcLearner::SavePolicy(const std::string& path, const std::string& family,
                           const std::vector<double>& params) const {
  rl::SavePolicy(path, *policy_, {policy_->config(), family, params});
}

BcResult TrainBc(const storage::Dataset& demos, const BcConfig& config, nn::ApbPolicy* policy,
                 int64_t log_every) {
  BcLearner learner(config, demos, policy);
  BcResult result;
  for (int64_t u = 0; u < config.updates; ++u) {
    const double loss = learner.Update();
    if (u % log_every == 0 || u + 1 == config.updates) {
      result.steps.push_back(u);
      result.losses.push_back(loss);
    }
  }
  return result;
}

std::vector<double> EvaluatePolicy(const nn::ApbPolicy& policy, const std::string& family,
                                   double param, int horizon, int episodes, uint64_t seed,
                                   int num_threads) {
  if (episodes < 1 || episodes > kMaxEvalEpisodes)
    throw Error("bc: --eval-episodes must be in 1.." + std::to_string(kMaxEvalEpisodes));
  if (num_threads < 0) throw Error("bc: --threads must be >= 0 (0: all cores)");
  const int family_horizon =
      RequireFamilyDims(family, param, policy.config().obs_dim, policy.config().act_dim,
                        "bc: the policy");  // other widths would read past a buffer
  if (policy.config().num_tasks != 1) throw Error("bc: the policy has more than one task");
  if (horizon < 1 || horizon > family_horizon)
    throw Error("bc: --eval-horizon must be in 1.." + std::to_string(family_horizon));
  Evaluator evaluator(family, {param}, {.episodes = episodes, .horizon = horizon}, seed,
                      num_threads);
  ApbEvalPolicy actor(policy);
  evaluator.Run(actor, 0);
  return evaluator.episode_returns();
}

}  // namespace apb::rl
