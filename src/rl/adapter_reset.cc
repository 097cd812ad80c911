#include "rl/adapter_reset.h"

#include <algorithm>

#include "common/error.h"
#include "rl/task_slices.h"

namespace apb::rl {

void ResetConfig::Validate() const { ValidateFields(*this, "reset"); }

void ResetTaskGroup(const ResetConfig& config, int task, Rng& rng, nn::ApbPolicy* policy,
                    nn::Adam* adam) {
  const int num_tasks = policy->config().num_tasks;
  const int group = GroupByName(policy->params(), config.group);
  if (!GroupIsPerTask(policy->params(), group, num_tasks))
    throw Error("reset: group '" + config.group + "' is shared by all tasks");
  if (config.group == "adapters") {
    if (config.init_scale > 0.0)
      policy->InitAdaptersScaledNormal(task, static_cast<float>(config.init_scale), rng);
    else
      policy->InitAdaptersFanIn(task, rng);
  } else {
    policy->f().InitFanInUniform(task, rng);
  }
  if (num_tasks == 1) {
    adam->ResetGroup(group);
    return;
  }
  for (const SliceRange& s : TaskSlices(policy->params(), group, num_tasks, task)) {
    std::fill_n(adam->m().begin() + s.offset, s.size, 0.0f);
    std::fill_n(adam->v().begin() + s.offset, s.size, 0.0f);
  }
}

}  // namespace apb::rl
