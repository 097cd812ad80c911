#include "rl/algos/maml_adapt.h"

#include <memory>

namespace apb::rl {

std::vector<MamlAdaptPoint> AdaptOnTask(const MamlRunConfig& config,
                                        std::span<const float> theta, double param,
                                        uint64_t seed) {
  OnPolicyConfig loop = config.loop;
  if (!config.test.family.empty()) loop.family = config.test.family;
  loop.params = {param};
  loop.envs_per_learner = config.test.trajectories;
  loop.resample_tasks = false;
  loop.reset_each_iteration = true;
  loop.steps = (config.test.steps + 1) * loop.rollout_steps;
  loop.eval_every = loop.steps;  // the loop's own evaluations (of θ') are not the protocol
  loop.eval_episodes = 1;
  loop.seed = seed;
  MamlConfig learner_config = config.learner;
  learner_config.inner_lr = config.test.lr;
  auto learner = std::make_unique<MamlLearner>(learner_config, LearnerDimsFor(loop),
                                               loop.envs_per_learner,
                                               MamlLearner::Mode::kAdapt);
  learner->SetTheta(theta);
  OnPolicyLoop run(loop, std::move(learner));
  run.Run(nullptr);
  std::vector<MamlAdaptPoint> curve;
  const int64_t batch = loop.envs_per_learner * loop.rollout_steps;
  const auto& history = run.learner_as<MamlLearner>().history();
  for (size_t k = 0; k < history.size(); ++k)
    curve.push_back({static_cast<int64_t>(k) * batch, history[k].pre_return});
  return curve;
}

}  // namespace apb::rl
