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

class BcLearner : public OfflineLearner {
 public:
  // `policy` from MakeBcPolicy, for the demonstrations' observation and action widths.
  BcLearner(const BcConfig& config, std::shared_ptr<const storage::Dataset> demos,
            std::unique_ptr<nn::ApbPolicy> policy);
  ~BcLearner() override;

  double Update() override;  // the minibatch's MSE before the step
  // The policy is deterministic: both modes give π(s).
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params) const override;
  double LearningSeconds() const override { return seconds_; }

  const nn::ApbPolicy& policy() const { return *policy_; }

 private:
  BcConfig config_;
  std::shared_ptr<const storage::Dataset> demos_;
  std::unique_ptr<nn::ApbPolicy> policy_;
  std::unique_ptr<nn::Adam> adam_;
  Rng rng_;
  double seconds_ = 0.0;
  nn::ApbPolicyCache cache_, act_cache_;
  nn::RowMatrix obs_, target_, d_action_;  // (batch x obs_dim), (batch x act_dim) x 2
};

}  // namespace apb::rl
