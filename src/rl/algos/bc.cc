#include "rl/algos/bc.h"

#include <chrono>

#include "common/error.h"
#include "rl/checkpoint_io.h"
#include "rl/policy_file.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {

BcLearner::BcLearner(const BcConfig& config, std::shared_ptr<const storage::Dataset> demos,
                     std::unique_ptr<nn::ApbPolicy> policy)
    : config_(config), demos_(std::move(demos)), policy_(std::move(policy)), rng_(config.seed, 1) {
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

void BcLearner::Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
                    std::span<Rng> rngs, nn::MatrixView actions) {
  if (obs.rows > act_cache_.capacity) act_cache_ = policy_->MakeCache(obs.rows);
  policy_->Forward(obs, obs.rows, act_cache_);  // one task: every row is the policy's
  const nn::ConstMatrixView a = policy_->Action(act_cache_, obs.rows);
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

}  // namespace apb::rl
