#include "rl/collect_actor.h"

#include <algorithm>
#include <map>

#include "common/error.h"
#include "rl/action_noise.h"
#include "rl/collect.h"
#include "rl/algos/network_dims.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

// The kind `apb sac` writes (rl/algos/sac.cc SavePolicy).
constexpr char kSacKind[] = "sac-tanh-gaussian";

// The actor network of SacNetworks: the same tensor names, so that the file's entry loads.
std::unique_ptr<nn::Mlp> SacActor(nn::ParamSet& params, int tasks, const LearnerPolicyInfo& i) {
  auto mlp = std::make_unique<nn::Mlp>(params, "actor", tasks,
                                       MlpDims(i.obs_dim, i.hidden, 2 * i.act_dim),
                                       nn::Activation::kRelu, nn::Activation::kNone,
                                       params.AddGroup("actor"));
  params.Allocate();
  return mlp;
}

// The same information in two files of one run: kind, sizes, family and task parameters.
bool SameLearners(const LearnerPolicyInfo& a, const LearnerPolicyInfo& b) {
  return a.kind == b.kind && a.num_tasks == b.num_tasks && a.obs_dim == b.obs_dim &&
         a.act_dim == b.act_dim && a.hidden == b.hidden && a.family == b.family &&
         a.params == b.params;
}

}  // namespace

ApbCollectActor::ApbCollectActor(std::unique_ptr<nn::ApbPolicy> policy, double noise)
    : policy_(std::move(policy)), noise_(noise) {
  if (policy_->config().num_tasks != 1) throw Error("collect: the policy must have one task");
  if (!(noise_ >= 0.0)) throw Error("collect: --noise must be >= 0");
}

void ApbCollectActor::Act(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) {
  const int64_t n = obs.rows;
  if (cache_.capacity < n) cache_ = policy_->MakeCache(n);  // once: the rows never grow
  policy_->Forward(obs, n, cache_);
  const nn::ConstMatrixView a = policy_->Action(cache_, n);
  std::copy_n(a.data, n * a.cols, actions.data);
  if (noise_ > 0.0)
    AddGaussianActionNoise(noise_, 1.0, static_cast<int>(n), static_cast<int>(a.cols), rngs,
                           {actions.data, static_cast<size_t>(n * a.cols)});
}

SacCollectActor::SacCollectActor(const std::string& path, int learner, bool stochastic)
    : SacCollectActor(ReadLearnerPolicyInfo(path), path, learner, stochastic) {}

SacCollectActor::SacCollectActor(LearnerPolicyInfo info, const std::string& path, int learner,
                                 bool stochastic)
    : info_(std::move(info)), stochastic_(stochastic),
      actor_(params_, "actor", 1, MlpDims(info_.obs_dim, info_.hidden, 2 * info_.act_dim),
             nn::Activation::kRelu, nn::Activation::kNone, params_.AddGroup("actor")),
      head_(info_.act_dim) {
  if (info_.kind != kSacKind)
    throw Error("collect: " + path + " is a '" + info_.kind + "' policy, not apb sac's '" +
                kSacKind + "'");
  if (learner < 0 || learner >= info_.num_tasks)
    throw Error("collect: --learner " + std::to_string(learner) + " out of range: " + path +
                " has " + std::to_string(info_.num_tasks) + " learner(s)");
  params_.Allocate();
  nn::ParamSet all;
  const std::unique_ptr<nn::Mlp> full = SacActor(all, info_.num_tasks, info_);
  const storage::CheckpointEntry entries[] = {{"actor", &all, nullptr}};
  storage::LoadCheckpoint(path, entries);
  CopyTaskBlock(all, learner, info_.num_tasks, &params_);
}

void SacCollectActor::Act(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) {
  const int64_t n = obs.rows;
  if (cache_.capacity < n) {  // once: the rows never grow
    cache_ = actor_.MakeCache(n);
    head_cache_ = head_.MakeCache(n);
  }
  actor_.Forward(obs, n, cache_);
  const nn::ConstMatrixView out = actor_.Output(cache_, n);
  if (stochastic_) {
    head_.Sample(out, rngs, head_cache_);
  } else {
    head_.Mode(out, head_cache_);
  }
  const nn::ConstMatrixView a = head_.Action(head_cache_, n);
  std::copy_n(a.data, n * a.cols, actions.data);
}

LoadedCollectActor LoadCollectActor(const std::string& path, const CollectActorOptions& o) {
  LoadedCollectActor out;
  const std::string learner = " learner " + std::to_string(o.learner);
  if (IsLearnerPolicyFile(path)) {
    if (o.noise != 0.0)
      throw Error("collect: --noise is for APB/TD3 actors; " + path +
                  " is a SAC policy, which samples its own actions (--deterministic: tanh(mean))");
    auto sac = std::make_unique<SacCollectActor>(path, o.learner, !o.deterministic);
    out.family = sac->info().family;
    out.param = sac->info().params.at(o.learner);
    out.description = path + " (sac)" + learner +
                      (o.deterministic ? ", deterministic actions" : ", sampled actions");
    out.actor = std::move(sac);
    return out;
  }
  if (o.deterministic)
    throw Error("collect: --deterministic is for SAC policies; the APB/TD3 actor of " + path +
                " is deterministic already");
  LoadedPolicy loaded = LoadPolicy(path);
  const int tasks = loaded.info.config.num_tasks;
  if (o.learner < 0 || o.learner >= tasks)
    throw Error("collect: --learner " + std::to_string(o.learner) + " out of range: " + path +
                " has " + std::to_string(tasks) + " learner(s)");
  out.family = loaded.info.family;
  out.param = loaded.info.params.at(o.learner);
  out.description = path + learner;
  if (o.noise > 0.0) out.description += ", Gaussian action noise " + std::to_string(o.noise);
  out.actor = std::make_unique<ApbCollectActor>(ExtractTask(*loaded.policy, o.learner), o.noise);
  return out;
}

void WriteSacLearnerPicks(const std::vector<std::string>& sources, const std::string& path,
                          const std::function<void(h5::File&)>& more) {
  APB_CHECK(!sources.empty());
  const LearnerPolicyInfo info = ReadLearnerPolicyInfo(sources.front());
  if (info.kind != kSacKind)
    throw Error(sources.front() + " is a '" + info.kind + "' policy, not apb sac's '" + kSacKind +
                "'");
  if (static_cast<size_t>(info.num_tasks) != sources.size())
    throw Error(sources.front() + " holds " + std::to_string(info.num_tasks) + " learners, not " +
                "the " + std::to_string(sources.size()) + " to pick");
  nn::ParamSet picked;
  const std::unique_ptr<nn::Mlp> out = SacActor(picked, info.num_tasks, info);
  std::map<std::string, std::vector<int>> learners_of;  // each file, the learners it gives
  for (size_t k = 0; k < sources.size(); ++k) learners_of[sources[k]].push_back(k);
  for (const auto& [source, learners] : learners_of) {
    if (!SameLearners(ReadLearnerPolicyInfo(source), info))
      throw Error(source + ": not a policy file of the same run as " + sources.front() +
                  " (another kind, size, family or task list)");
    nn::ParamSet all;
    const std::unique_ptr<nn::Mlp> net = SacActor(all, info.num_tasks, info);
    const storage::CheckpointEntry entries[] = {{"actor", &all, nullptr}};
    storage::LoadCheckpoint(source, entries);
    for (size_t i = 0; i < picked.tensors().size(); ++i) {  // every tensor is stacked by task
      APB_CHECK(picked.tensors()[i].size % info.num_tasks == 0);
      const int64_t block = picked.tensors()[i].size / info.num_tasks;
      for (int k : learners)
        std::copy_n(all.Value(static_cast<int>(i)) + k * block, block,
                    picked.Value(static_cast<int>(i)) + k * block);
    }
  }
  SaveLearnerPolicy(path, picked, info, more);
}

}  // namespace apb::rl
