// What the run plumbing of the tool (progress line, run directory, curve files, checkpoints,
// --resume) needs of a training loop, whatever its algorithm: the off-policy loop (TD3, APB,
// SAC), and later the on-policy and offline loops. Loops report progress and the curve as data;
// they never print.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace apb::rl {

// One evaluation: the mean undiscounted return of every learner (task or seed) over the
// protocol's episodes.
struct EvalPoint {
  int64_t step = 0;
  std::vector<double> returns;  // (num_learners)
  double Mean() const;
};

struct RunProgress {
  int64_t step = 0, total = 0;
  double seconds = 0.0;          // since Run started
  // rates over the last minute (the last 5 minutes with a block schedule)
  double steps_per_s = 0.0;      // lockstep steps per second
  double env_steps_per_s = 0.0;  // all learners together
  double updates_per_s = 0.0;    // learner updates (task-updates) per second
  double last_loss = 0.0;        // the learner's main loss (TD3, SAC: the critic's)
  const EvalPoint* last_eval = nullptr;
};

// What a checkpoint records of its run: `description` names it for people (the command and the
// resolved config); a checkpoint is refused unless its `identity` (the description less what a
// resumed run may change: the thread count, the step budget) equals the resuming run's.
struct RunDescription {
  std::string description;
  std::string identity;
};

class TrainingRun {
 public:
  virtual ~TrainingRun() = default;

  // Runs until the step budget, calling on_progress about every `progress_seconds` and
  // on_eval after every evaluation (either may be empty).
  virtual void Run(const std::function<void(const RunProgress&)>& on_progress,
                   const std::function<void(const EvalPoint&)>& on_eval,
                   double progress_seconds) = 0;

  virtual int64_t step() const = 0;
  virtual int64_t total_steps() const = 0;
  virtual const std::vector<EvalPoint>& curve() const = 0;
  virtual const std::string& family() const = 0;
  virtual const std::vector<double>& params() const = 0;  // one task parameter per learner
  // What the curve's values are: evaluation returns, or a training loss for learners that
  // are not evaluated in an environment while they train (rl/loss_curve_loop.h).
  virtual std::string curve_quantity() const { return "return"; }

  // Everything the rest of the run depends on, written to `path` atomically (a crash mid-write
  // keeps the previous file). LoadCheckpoint refuses a checkpoint of another identity or past
  // the step budget; on any error the run is unusable (build a new one). A run built with the
  // same config and prepared the same way, then loaded, continues bit-identically.
  virtual void SaveCheckpoint(const std::string& path, const RunDescription& run) const = 0;
  virtual void LoadCheckpoint(const std::string& path, const RunDescription& run) = 0;
  // Run calls `hook` after every `every` steps (after that step's evaluation), and once more
  // when it ends between two such steps; every = 0: never. Loops hand the two to their
  // schedule (rl/run_schedule.h); a wrapper of another run forwards them.
  virtual void set_checkpoint_hook(int64_t every, std::function<void()> hook) {
    checkpoint_every_ = every;
    checkpoint_hook_ = std::move(hook);
  }

  // The learned policy as a file that `apb collect`, `apb adapt --backbone` or behaviour
  // cloning read (written after every evaluation).
  virtual void SavePolicy(const std::string& path) const = 0;
  // Files a finished run leaves besides the curve and the policy (e.g. the replay-state
  // sample of `apb coverage`), into `dir`.
  virtual void WriteFinalFiles(const std::string& dir) const {}
  // One line: where the wall time went.
  virtual std::string TimingSummary() const = 0;

 protected:
  int64_t checkpoint_every_ = 0;
  std::function<void()> checkpoint_hook_;
};

}  // namespace apb::rl
