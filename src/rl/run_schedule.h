// The control flow every training loop's Run shares: an optional evaluation before the first
// unit of work, then units (an environment step, an update, an iteration of several steps)
// until the budget; an evaluation and a checkpoint on the first unit boundary at or past each
// of their multiples (evaluations also at the budget), the progress about every
// progress_seconds, and a last checkpoint when the run ends between two, so that a finished
// run can be extended to a larger budget.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "rl/training_run.h"

namespace apb::rl {

struct RunSchedule {
  int64_t budget = 0;            // units the run ends at
  int64_t eval_every = 0;        // units; 0: no evaluation but the first
  int64_t checkpoint_every = 0;  // units; 0: no checkpoint
  double progress_seconds = 1.0;
  int num_threads = 0;           // bounds the run's parallelism, learning included; 0: all cores
};

struct RunHooks {
  std::function<int64_t()> position;  // units done so far
  std::function<void()> advance;      // one or more units of work
  std::function<void()> evaluate;     // may be empty
  std::function<void()> checkpoint;   // may be empty
  std::function<void(double seconds)> report;  // seconds since this Run's start
  bool evaluate_first = false;
};

// Returns the seconds spent in `evaluate`.
double RunOnSchedule(const RunSchedule& schedule, const RunHooks& hooks);

// The evaluate hook of a loop whose evaluations append to its curve: `curve` gets evaluate()'s
// point, then on_eval (may be empty) sees it.
template <class Evaluate>
std::function<void()> AppendTo(std::vector<EvalPoint>& curve, Evaluate evaluate,
                               const std::function<void(const EvalPoint&)>& on_eval) {
  return [&curve, evaluate, &on_eval] {
    curve.push_back(evaluate());
    if (on_eval) on_eval(curve.back());
  };
}

}  // namespace apb::rl
