// PEARL's meta-training loop (oyster's rl_algorithm.py train(), Rakelly et al. 2019 Alg. 1):
// per-task RL replay buffers and per-task encoder buffers; in iteration 0 initial_steps of
// every training task with z from the prior; then every iteration, for tasks_per_iteration
// distinct training tasks: clear the task's encoder buffer, collect prior_steps with z from
// the prior (into both buffers), posterior_steps and extra_posterior_steps with z re-inferred
// from the encoder buffer after every trajectory (the first into both buffers, the second into
// the RL buffer only), then train_steps gradient steps of the learner (rl/algos/pearl.h).
// The collection tasks run in lockstep in one BatchSim. Evaluation every eval_every iterations
// on the test tasks (the OOD task), each from the same environment and z streams:
// eval_episodes consecutive episodes per task with the context carried across them
// (rl/evaluation.h), deterministic actions; the curve's point is the last
// episode's return (oyster's AverageReturn_all_test_tasks), at the training env steps so far.
// Over MPI ranks (docs/distributed.md, "PEARL") each rank collects its own block of the
// training tasks (the chosen tasks of an iteration that are its) and holds their buffers; every
// task draws from its own streams, so its data do not depend on which tasks share its lockstep
// batch or rank. Rank 0 evaluates and holds the run's env step count.
// Why a loop of its own and not the off-policy loop: PEARL's environments change task every
// phase, its data go to two kinds of buffer, and its updates come in blocks per iteration over
// a meta-batch of tasks rather than one learner per environment; hosting that in
// OffPolicyLoop would give it three modes and TD3/SAC nothing.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "dist/communicator.h"
#include "rl/algos/pearl.h"
#include "rl/evaluation.h"
#include "rl/replay_buffer.h"
#include "rl/training_run.h"
#include "sim/batch_sim.h"
#include "sim/registry.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

struct PearlLoopConfig {
  std::string family = "cheetah-vel";  // the training tasks' family
  std::vector<double> params = {0.0};  // the training tasks
  std::string test_family;             // "": `family`
  std::vector<double> test_params;     // empty: the test family's OOD tasks
  int64_t iterations = 500;
  int64_t initial_steps = 2000;         // per training task, iteration 0
  int tasks_per_iteration = 5;
  int64_t prior_steps = 400;
  int64_t posterior_steps = 0;
  int64_t extra_posterior_steps = 600;
  int64_t train_steps = 2000;           // gradient steps per iteration
  int64_t buffer_size = 100000;         // RL buffer per task
  int64_t eval_every = 10;              // iterations
  int eval_episodes = 3;                // consecutive episodes per test task
  bool never_terminate = false;
  uint64_t seed = 0;
  int num_threads = 0;

  // The family of the test tasks: test_family, or the training family when it is empty.
  const std::string& TestFamily() const { return test_family.empty() ? family : test_family; }
  void Validate() const;
};

template <class V>
void VisitFields(PearlLoopConfig& c, V& v) {
  v.Field("family", c.family, {.choices = sim::FamilyNames()});
  v.Field("params", c.params, {.lo = -1e6, .hi = 1e6, .min_size = 1, .max_size = 4096});
  v.Field("test_family", c.test_family, {});
  v.Field("test_params", c.test_params, {.lo = -1e6, .hi = 1e6, .max_size = 4096});
  v.Field("iterations", c.iterations, {.lo = 1, .hi = 1e9, .identity = false});
  v.Field("initial_steps", c.initial_steps, {.lo = 0, .hi = 1e9});
  v.Field("tasks_per_iteration", c.tasks_per_iteration, {.lo = 1, .hi = 4096});
  v.Field("prior_steps", c.prior_steps, {.lo = 0, .hi = 1e9});
  v.Field("posterior_steps", c.posterior_steps, {.lo = 0, .hi = 1e9});
  v.Field("extra_posterior_steps", c.extra_posterior_steps, {.lo = 0, .hi = 1e9});
  v.Field("train_steps", c.train_steps, {.lo = 0, .hi = 1e9});
  v.Field("buffer_size", c.buffer_size, {.lo = 1, .hi = 1e8});
  v.Field("eval_every", c.eval_every, {.lo = 1, .hi = 1e9});
  v.Field("eval_episodes", c.eval_episodes, {.lo = 1, .hi = 10000});
  v.Field("never_terminate", c.never_terminate, {});
  v.Field("seed", c.seed, {.lo = 0, .hi = 9.0e15});
  v.Field("threads", c.num_threads, {.lo = 0, .hi = 4096, .identity = false});
}

// `apb pearl`: the loop, PEARL's keys in [pearl], its SAC's in [sac].
struct PearlRunConfig {
  PearlLoopConfig loop;
  PearlConfig pearl;
  SacConfig sac = PearlSacDefaults();
  void Validate() const;
};

template <class V>
void VisitFields(PearlRunConfig& c, V& v) {
  VisitFields(c.loop, v);
  v.Section("pearl", c.pearl);
  v.Section("sac", c.sac);
}

class PearlLoop : public TrainingRun {
 public:
  // comm: the run's processes (null: one process); more ranks than training tasks are refused.
  explicit PearlLoop(const PearlRunConfig& config, dist::Communicator* comm = nullptr);
  ~PearlLoop() override;

  void Run(const std::function<void(const RunProgress&)>& on_progress,
           const std::function<void(const EvalPoint&)>& on_eval = {},
           double progress_seconds = 1.0) override;
  // Rank 0 evaluates; the other ranks return the point without returns.
  EvalPoint Evaluate();

  // The run's unit is the iteration; evaluation points sit at training env steps.
  int64_t step() const override { return iteration_; }
  int64_t total_steps() const override { return config_.loop.iterations; }
  const std::vector<EvalPoint>& curve() const override { return curve_; }
  const std::string& family() const override { return config_.loop.family; }
  const std::vector<double>& params() const override { return config_.loop.params; }
  void SaveCheckpoint(const std::string& path, const RunDescription& run) const override;
  void LoadCheckpoint(const std::string& path, const RunDescription& run) override;
  void SavePolicy(const std::string& path) const override;
  // DIR/adaptation.csv (every evaluation's episode returns against the env steps on the test
  // task) and DIR/encoder.h5.
  void WriteFinalFiles(const std::string& dir) const override;
  std::string TimingSummary() const override;

  const PearlRunConfig& config() const { return config_; }
  PearlLearner& learner() { return *learner_; }
  // The run's training env steps (every rank's, as of the last iteration; on rank 0).
  int64_t env_steps() const { return env_steps_; }
  const std::vector<double>& test_params() const { return test_params_; }
  // Every evaluation's returns, (test tasks x eval_episodes) each, in episode order.
  const std::vector<std::vector<double>>& eval_episode_returns() const { return eval_returns_; }
  // This rank's training tasks' buffers (task learner().block().lo + i at i).
  const MultiTaskReplay& replay() const { return *rl_; }
  const MultiTaskReplay& encoder_replay() const { return *enc_; }

 private:
  void Iterate();
  // The checkpoint's contents below the header (rl/algos/pearl_loop_checkpoint.cc).
  void WriteState(h5::File& f) const;
  void ReadState(const h5::File& f);
  // Collects `steps` per task (whole episodes) for `tasks` (this rank's, local indices, at
  // most num_envs) in lockstep, each from its own streams.
  void Collect(const std::vector<int>& tasks, int64_t steps, bool posterior, bool into_encoder);
  // Environment e draws from local task tasks[e]'s stream.
  void UseTaskSimStreams(const std::vector<int>& tasks);
  Rng SimStream(int env) const;
  void ClearEncoderBuffer(int task);
  void CountEnvSteps();

  PearlRunConfig config_;
  std::vector<double> test_params_;
  std::unique_ptr<PearlLearner> learner_;
  std::unique_ptr<sim::BatchSim> sim_;  // tasks_per_iteration collection environments
  std::unique_ptr<MultiTaskReplay> rl_, enc_;
  int64_t encoder_capacity_ = 0;
  std::unique_ptr<dist::Communicator> own_comm_;  // one process: the local one
  dist::Communicator* comm_;
  // (this rank's tasks) each task's streams: exploration, its collection z, its env's
  std::vector<Rng> explore_rng_, collect_rng_, sim_rng_;
  std::vector<Rng> env_rng_;      // (collection envs) the exploration streams while collecting
  Rng task_rng_;                  // the tasks of each iteration's collection (every rank's)
  std::vector<double> sim_params_;
  int64_t iteration_ = 0, env_steps_ = 0, updates_ = 0;
  int64_t local_env_steps_ = 0;  // this rank's tasks' env steps
  double last_loss_ = 0.0;
  double sim_seconds_ = 0.0, eval_seconds_ = 0.0;
  std::vector<EvalPoint> curve_;
  std::vector<std::vector<double>> eval_returns_;
  nn::RowMatrix obs_, actions_;  // (collection envs x dim)
};

// One evaluation on the test tasks: the last episode's return per task at env_steps, and every
// episode's (test tasks x eval_episodes, in episode order).
struct PearlTestResult {
  EvalPoint last;
  std::vector<double> returns;
};

// The fields that decide a run's meta-trained policy and encoder (all but the test: its family,
// tasks and episodes, and the thread count) as TOML; the policy file records them.
std::string PearlMetaTrainingToml(PearlRunConfig config);
// The evaluation of a policy file of apb pearl (actor and encoder) on config's test tasks:
// the same as the final evaluation of the run that wrote it, when the test is the same.
PearlTestResult TestPearlPolicy(const PearlRunConfig& config, const std::string& policy);

}  // namespace apb::rl
