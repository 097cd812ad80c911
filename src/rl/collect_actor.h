// What `Collect` (rl/collect.h) rolls out: an actor that maps a batch of observations, one row
// per environment, to actions, drawing any randomness from that environment's own stream (the
// dataset is then the same bits on any thread count). Two kinds: a one-task APB/TD3 actor,
// deterministic with optional Gaussian action noise, and learner k of an `apb sac` policy file,
// tanh(mean) or a sample of its tanh-Gaussian (the reference's "medium" data are sampled:
// baselines.md §7.1).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/rng.h"
#include "nn/apb_policy.h"
#include "nn/mlp.h"
#include "nn/params.h"
#include "nn/tanh_gaussian.h"
#include "nn/tensor.h"
#include "rl/policy_file.h"

namespace apb::rl {

class CollectActor {
 public:
  virtual ~CollectActor() = default;
  virtual int64_t obs_dim() const = 0;
  virtual int64_t act_dim() const = 0;
  // obs (n x obs_dim) -> actions (n x act_dim); rngs: (n) environment e's action stream.
  virtual void Act(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) = 0;
};

// A one-task APB/TD3 actor (num_tasks == 1); noise > 0 adds N(0, noise^2) to every action
// dimension, clipped to [-1, 1] (TD3's exploration noise, rl/action_noise.h).
class ApbCollectActor final : public CollectActor {
 public:
  ApbCollectActor(std::unique_ptr<nn::ApbPolicy> policy, double noise);
  int64_t obs_dim() const override { return policy_->config().obs_dim; }
  int64_t act_dim() const override { return policy_->config().act_dim; }
  void Act(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) override;

 private:
  std::unique_ptr<nn::ApbPolicy> policy_;
  double noise_;
  nn::ApbPolicyCache cache_;
};

// Learner `learner` of an `apb sac` policy file (kind "sac-tanh-gaussian"): stochastic samples
// tanh(mean + std * eps), eps from each row's stream, or the deterministic tanh(mean).
class SacCollectActor final : public CollectActor {
 public:
  // Throws apb::Error naming the file (another kind, bad attributes) or --learner.
  SacCollectActor(const std::string& path, int learner, bool stochastic);
  int64_t obs_dim() const override { return info_.obs_dim; }
  int64_t act_dim() const override { return info_.act_dim; }
  void Act(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) override;
  const LearnerPolicyInfo& info() const { return info_; }

 private:
  SacCollectActor(LearnerPolicyInfo info, const std::string& path, int learner, bool stochastic);

  LearnerPolicyInfo info_;
  bool stochastic_;
  nn::ParamSet params_;
  nn::Mlp actor_;  // obs -> hidden -> [mean | log_std], one task
  nn::TanhGaussian head_;
  nn::MlpCache cache_;
  nn::TanhGaussianCache head_cache_;
};

// A policy file of either kind, ready to roll out: which learner, and how it acts.
struct CollectActorOptions {
  int learner = 0;
  bool deterministic = false;  // SAC: tanh(mean) instead of samples (APB/TD3 always are)
  double noise = 0.0;          // APB/TD3 only: Gaussian action noise sigma
};
struct LoadedCollectActor {
  std::unique_ptr<CollectActor> actor;
  std::string family;          // the file's task family
  double param = 0.0;          // the learner's task parameter
  std::string description;     // e.g. "sac learner 2, sampled actions", recorded in the dataset
};
// Throws apb::Error naming the file, --learner, or a flag that does not fit the file's kind.
LoadedCollectActor LoadCollectActor(const std::string& path, const CollectActorOptions& options);

// Writes an `apb sac` policy file whose learner k is learner k of sources[k], policy files of
// one run (the same sizes and tasks; a file named twice is read once): Meta-DT's stage 0 keeps
// each task's medium checkpoint so, in one file of one checkpoint's size. `more` as for
// SaveLearnerPolicy. Throws apb::Error naming a file of another kind, size or task list.
void WriteSacLearnerPicks(const std::vector<std::string>& sources, const std::string& path,
                          const std::function<void(h5::File&)>& more = {});

}  // namespace apb::rl
