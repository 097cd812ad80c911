// Behaviour cloning (apb.md §7) as an offline learner (rl/offline_loop.h): a deterministic APB
// policy fitted to demonstrated actions by MSE with Adam, minibatches drawn uniformly with
// replacement. APB-BC trains only g, h on a frozen backbone, the full model everything
// (rl/behaviour_cloning.h builds either policy).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "nn/adam.h"
#include "nn/apb_policy.h"
#include "rl/behaviour_cloning.h"
#include "rl/offline_loop.h"
#include "storage/dataset.h"

namespace apb::rl {

// The settable fields of behaviour cloning (its seed and number of updates are the loop's).
template <class V>
void VisitFields(BcConfig& c, V& v) {
  v.Field("mode", c.mode, {.choices = {"apb", "full"}});
  v.Field("batch", c.batch, {.lo = 1, .hi = kMaxBcBatch});
  v.Field("lr", c.learning_rate, {.lo = 0, .hi = 100});  // 0: per family
  v.Field("init_scale", c.init_scale, {.lo = -1e6, .hi = 100});  // < 0: per family
  v.Field("backbone_learner", c.backbone_learner, {.lo = 0, .hi = 4096});
  v.Field("hidden", c.hidden, {.lo = 1, .hi = kMaxBcWidth, .min_size = 1,
                               .max_size = static_cast<int64_t>(kMaxBcLayers)});
}

// `apb bc`: the offline loop (the demonstrations' task, the evaluation protocol), the files it
// reads, and behaviour cloning's own settings in [bc].
struct BcRunConfig {
  OfflineConfig loop;
  std::string demos;     // the demonstration dataset
  std::string backbone;  // apb mode: the policy file whose backbone is frozen
  BcConfig bc;
};

template <class V>
void VisitFields(BcRunConfig& c, V& v) {
  VisitFields(c.loop, v);
  v.Field("demos", c.demos, {.min_size = 1});
  v.Field("backbone", c.backbone, {});
  v.Section("bc", c.bc);
}

// A one-task deterministic APB policy as a policy under evaluation (both modes give π(s)).
class ApbEvalPolicy final : public EvalPolicy {
 public:
  explicit ApbEvalPolicy(const nn::ApbPolicy& policy) : policy_(policy) {}
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;

 private:
  const nn::ApbPolicy& policy_;
  nn::ApbPolicyCache cache_;  // grown to the largest evaluation batch
};

class BcLearner : public OfflineLearner {
 public:
  // `policy` from MakeBcPolicy, for the demonstrations' observation and action widths.
  BcLearner(const BcConfig& config, std::shared_ptr<const storage::Dataset> demos,
            std::unique_ptr<nn::ApbPolicy> policy);
  // The same on a policy (and demonstrations) the caller keeps alive.
  BcLearner(const BcConfig& config, const storage::Dataset& demos, nn::ApbPolicy* policy);
  ~BcLearner() override;

  double Update() override;  // the minibatch's MSE before the step
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override {
    actor_.Act(obs, rows_per_learner, mode, rngs, actions);
  }
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params) const override;
  double LearningSeconds() const override { return seconds_; }

  const nn::ApbPolicy& policy() const { return *policy_; }

 private:
  void Init();

  BcConfig config_;
  std::shared_ptr<const storage::Dataset> demos_;
  std::unique_ptr<nn::ApbPolicy> owned_;  // null when borrowed
  nn::ApbPolicy* policy_;
  ApbEvalPolicy actor_;
  std::unique_ptr<nn::Adam> adam_;
  Rng rng_;
  double seconds_ = 0.0;
  nn::ApbPolicyCache cache_;
  nn::RowMatrix obs_, target_, d_action_;  // (batch x obs_dim), (batch x act_dim) x 2
};

struct BcResult {
  std::vector<int64_t> steps;  // (L) update index of each logged loss
  std::vector<double> losses;  // (L) minibatch MSE (mean over rows of the squared error sum)
};

// Fits `policy` to the (observation, action) pairs of `demos` with config.updates updates of
// a BcLearner (without the loop: no evaluation, no checkpoint); logs the loss every
// `log_every` updates.
BcResult TrainBc(const storage::Dataset& demos, const BcConfig& config, nn::ApbPolicy* policy,
                 int64_t log_every = 100);

// Undiscounted returns of `episodes` deterministic episodes of at most `horizon` steps
// (1..family horizon) through the shared evaluation protocol (rl/evaluation.h).
std::vector<double> EvaluatePolicy(const nn::ApbPolicy& policy, const std::string& family,
                                   double param, int horizon, int episodes, uint64_t seed,
                                   int num_threads = 0);

}  // namespace apb::rl
