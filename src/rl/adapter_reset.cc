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
  } else if (adam->task_steps(group).empty()) {
    throw Error("reset: group '" + config.group + "' of " + std::to_string(num_tasks) +
                " tasks has no per-task Adam step counts (UsePerTaskAdamSteps)");
  } else {
    adam->ResetTask(group, task);  // the task's moments and its own step count
  }
}

void UsePerTaskAdamSteps(const nn::ParamSet& params, int num_tasks, nn::Adam* adam) {
  for (int g = 0; g < static_cast<int>(params.groups().size()); ++g) {
    if (num_tasks == 1 || !GroupIsPerTask(params, g, num_tasks)) continue;
    std::vector<std::vector<nn::Adam::Range>> ranges(num_tasks);
    for (int k = 0; k < num_tasks; ++k)
      for (const SliceRange& s : TaskSlices(params, g, num_tasks, k))
        ranges[k].emplace_back(s.offset, s.offset + s.size);
    adam->SetTaskRanges(g, std::move(ranges));
  }
}

}  // namespace apb::rl
