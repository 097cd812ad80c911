// TD3 as an off-policy learner (rl/off_policy_learner.h): the update of rl/algos/td3.h plus its
// exploration — Gaussian action noise, or parameter noise on an acting copy of the policy
// (apb.md §4) — and the periodic reset of a parameter group. The same learner is APB: with a
// shared backbone it is APB meta-training (Algorithm 1), with a frozen loaded backbone the OOD
// adaptation (rl/adaptation.h prepares the actor).
#pragma once

#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "rl/adapter_reset.h"
#include "rl/algos/td3.h"
#include "rl/off_policy_learner.h"
#include "rl/off_policy_loop.h"
#include "rl/param_noise.h"

namespace apb::rl {

struct Td3LearnerConfig {
  std::string explore = "action";  // "action": Gaussian action noise; "param": parameter noise
  double expl_noise = 0.1;         // Gaussian action noise σ
  ParamNoiseConfig param_noise;    // used with explore = "param"
  ResetConfig reset;               // periodic reset of a group (every_episodes 0: off)
  Td3Config td3;                   // num_tasks, obs_dim, act_dim and seed come from LearnerDims
};

template <class V>
void VisitFields(Td3LearnerConfig& c, V& v) {
  v.Field("explore", c.explore, {.choices = {"action", "param"}});
  v.Field("expl_noise", c.expl_noise, {.lo = 0, .hi = 100});
  v.Section("param_noise", c.param_noise);
  v.Section("reset", c.reset);
  v.Section("td3", c.td3);
}

// `apb td3`, `apb meta-train` and `apb adapt`: the loop and the learner.
struct Td3RunConfig {
  OffPolicyConfig loop;
  Td3LearnerConfig learner;
  void Validate() const {
    loop.Validate();
    ValidateFields(learner, "td3 learner");
  }
};

template <class V>
void VisitFields(Td3RunConfig& c, V& v) {
  VisitFields(c.loop, v);
  VisitFields(c.learner, v);
}

class Td3Learner : public OffPolicyLearner {
 public:
  Td3Learner(const Td3LearnerConfig& config, const LearnerDims& dims);

  void Start(std::span<Rng> explore_rngs) override;
  void Explore(nn::ConstMatrixView obs, std::span<Rng> rngs, nn::MatrixView actions) override;
  // Deterministic: π(s). Sampled: π(s) plus the exploration's Gaussian action noise.
  void Act(nn::ConstMatrixView obs, int64_t rows_per_learner, ActionMode mode,
           std::span<Rng> rngs, nn::MatrixView actions) override;
  double Update(const MultiTaskReplay& replay) override;
  void OnEpisodeEnd(int learner, int64_t episodes, Rng& rng) override;  // the periodic reset
  void OnEpisodeStart(int learner, Rng& rng) override;  // a new perturbation from the actor
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  void SavePolicy(const std::string& path, const std::string& family,
                  const std::vector<double>& params) const override;
  double LearningSeconds() const override { return td3_->timing().Total(); }
  std::string LearningStages() const override;

  // Changes the actor before training (load or freeze a backbone, re-initialise adapters);
  // the target and the acting copy follow (new perturbations from the exploration streams).
  void PrepareActor(const std::function<void(nn::ApbPolicy&)>& change,
                    std::span<Rng> explore_rngs);

  const Td3LearnerConfig& config() const { return config_; }
  Td3& td3() { return *td3_; }
  const Td3& td3() const { return *td3_; }
  const ParamNoise* param_noise() const { return param_noise_.get(); }
  nn::ApbPolicy* acting_policy() { return acting_.get(); }

 private:
  void AdaptParamNoise(const MultiTaskReplay& replay);

  Td3LearnerConfig config_;
  std::unique_ptr<Td3> td3_;
  std::unique_ptr<ParamNoise> param_noise_;
  std::unique_ptr<nn::ApbPolicy> acting_;  // perturbed copy of the actor (explore = "param")
  nn::ApbPolicyCache acting_cache_, adapt_clean_cache_, adapt_noisy_cache_;
  std::unique_ptr<StackedBatch> adapt_batch_;
  std::vector<Rng> adapt_rng_;  // (num_learners) states for the adaptive rule
};

// The loop of a TD3 run with its learner; the learner is loop->learner_as<Td3Learner>().
// comm: the run's processes when split over MPI ranks (rl/off_policy_loop.h); null: one.
std::unique_ptr<OffPolicyLoop> MakeTd3Loop(const Td3RunConfig& config,
                                           dist::Communicator* comm = nullptr);

}  // namespace apb::rl
