// DIR/adaptation.csv of the methods that infer the task from their own episodes (PEARL,
// VariBAD): every test evaluation's episodes on the test (OOD) tasks, in order, against the
// environment steps taken on the test task by the episode's end. One row per evaluation,
// test task and episode: train_env_steps, test_param, episode (1-based), test_steps, return.
// VariBAD's DIR/eval_episodes.csv has the same layout for its evaluation on training tasks.
#pragma once

#include <string>
#include <vector>

#include "rl/training_run.h"

namespace apb::rl {

// curve[i].step: the training step of evaluation i; returns[i]: its (test tasks x episodes)
// episode returns, task-major; horizon: the test family's episode length. Written atomically;
// `who` names the command in the error of a failed write.
void WriteTestEpisodesCsv(const std::string& path, const std::vector<EvalPoint>& curve,
                          const std::vector<double>& test_params, int episodes, int horizon,
                          const std::vector<std::vector<double>>& returns, const std::string& who);

}  // namespace apb::rl
