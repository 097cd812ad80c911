// A TD3 run as the tests drive it: the off-policy loop and its TD3 learner.
#pragma once

#include <functional>
#include <memory>

#include "rl/algos/td3_learner.h"

namespace apb::rl {

struct Td3Run {
  explicit Td3Run(const Td3RunConfig& config) : loop(MakeTd3Loop(config)) {}
  Td3Learner& learner() const { return loop->learner_as<Td3Learner>(); }
  Td3& td3() const { return learner().td3(); }
  void PrepareActor(const std::function<void(nn::ApbPolicy&)>& change) const {
    learner().PrepareActor(change, loop->explore_rngs());
  }

  std::unique_ptr<OffPolicyLoop> loop;
};

}  // namespace apb::rl
