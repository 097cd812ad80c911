// PearlLoop checkpoints (format "apb-pearl-checkpoint"; header attributes as every loop's):
//   loop/{iteration,updates,last_loss} (1); loop/task_rng (4)          shared by every rank
//   loop/{explore,collect,sim}_rng (tasks x 4)                         per training task
//   replay/<t>/, encoder_replay/<t>/                                   per training task
//   learner/...                                                        shared networks, streams
//   loop/env_steps (1); loop/curve_*; loop/eval_returns (m x tests*k); eval/...   rank 0's: it
//                                           counts every rank's env steps and evaluates alone
//   loop/sim_params (n); sim/...            rank 0's collection environments: every phase
//                                           resets them from its tasks' own streams, so no
//                                           later data depend on their state
// Over MPI ranks the file is the one-process file (rl/rank_checkpoint.h); a rank that resumes
// takes its tasks' rows and groups, and rank 0's values where the file has them.
#include "rl/algos/pearl_loop.h"

#include "common/error.h"
#include "rl/checkpoint_io.h"
#include "rl/rank_checkpoint.h"
#include "rl/sim_state_file.h"
#include "storage/learner_blocks.h"

namespace apb::rl {
namespace {

constexpr const char* kFormat = "apb-pearl-checkpoint";
constexpr int64_t kFormatVersion = 2;  // 2: per-task streams, per-slot update streams

void CheckHeader(const h5::File& f, const RunDescription& run) {
  if (f.ReadStringAttribute("/", "format") != kFormat) f.Fail("/", "not a pearl run checkpoint");
  if (f.ReadIntAttribute("/", "format_version") != kFormatVersion)
    f.Fail("/", "format_version differs from this build's " + std::to_string(kFormatVersion));
  if (f.ReadStringAttribute("/", "identity") != run.identity)
    f.Fail("/", "written by a different run configuration");
}

template <class T>
void WriteRankZero(h5::File& f, const std::string& name, const std::vector<T>& v,
                   h5::Shape shape = {}) {
  WriteVector(f, name, v, std::move(shape));
  storage::MarkRankZero(f, name);
}

}  // namespace

void PearlLoop::SaveCheckpoint(const std::string& path, const RunDescription& run) const {
  SaveRankCheckpoint(
      path, comm_, static_cast<int64_t>(config_.loop.params.size()),
      [&](h5::File& f) { WriteRunHeader(f, std::string(kFormat), kFormatVersion, run); },
      [&](h5::File& f) { WriteState(f); });
}

void PearlLoop::WriteState(h5::File& f) const {
  WriteVector(f, "loop/iteration", std::vector<int64_t>{iteration_});
  WriteVector(f, "loop/updates", std::vector<int64_t>{updates_});
  WriteVector(f, "loop/last_loss", std::vector<double>{last_loss_});
  WriteVector(f, "loop/task_rng", PackStates(std::span<const Rng>(&task_rng_, 1)));
  const hsize_t tasks = explore_rng_.size();
  WriteLearnerRows(f, "loop/explore_rng", PackStates(explore_rng_), {tasks, 4});
  WriteLearnerRows(f, "loop/collect_rng", PackStates(collect_rng_), {tasks, 4});
  WriteLearnerRows(f, "loop/sim_rng", PackStates(sim_rng_), {tasks, 4});
  rl_->Save(f, "replay");
  enc_->Save(f, "encoder_replay");
  learner_->Save(f, "learner");
  WriteRankZero(f, "loop/sim_params", sim_params_);
  WriteSimState(f, "sim", sim_->SaveState(), /*envs_are_learners=*/false);
  if (comm_->rank() > 0) return;  // what only rank 0 holds
  WriteRankZero(f, "loop/env_steps", std::vector<int64_t>{env_steps_});
  WriteCurve(f, "loop", curve_, test_params_.size());
  for (const char* name : {"loop/curve_steps", "loop/curve_returns"}) storage::MarkRankZero(f, name);
  WriteRows(f, "loop/eval_returns", eval_returns_,
            test_params_.size() * config_.loop.eval_episodes);
  storage::MarkRankZero(f, "loop/eval_returns");
}

void PearlLoop::LoadCheckpoint(const std::string& path, const RunDescription& run) {
  LoadRankCheckpoint(
      path, comm_, static_cast<int64_t>(config_.loop.params.size()),
      [&](const h5::File& f) { CheckHeader(f, run); }, [&](const h5::File& f) { ReadState(f); });
}

void PearlLoop::ReadState(const h5::File& f) {
  const int64_t iteration = ReadVector<int64_t>(f, "loop/iteration", {1})[0];
  const int64_t env_steps = ReadVector<int64_t>(f, "loop/env_steps", {1})[0];
  const int64_t updates = ReadVector<int64_t>(f, "loop/updates", {1})[0];
  if (iteration < 0 || env_steps < 0 || updates < 0)
    f.Fail("loop/iteration", "negative counters (corrupt data)");
  if (iteration > config_.loop.iterations)
    f.Fail("loop/iteration", "the checkpoint is at iteration " + std::to_string(iteration) +
                                 ", past this run's budget of " +
                                 std::to_string(config_.loop.iterations));
  const double last_loss = ReadVector<double>(f, "loop/last_loss", {1})[0];
  const hsize_t n = sim_params_.size(), tasks = explore_rng_.size(), tests = test_params_.size();
  const auto explore = ReadVector<uint64_t>(f, "loop/explore_rng", {tasks, 4});
  const auto collect = ReadVector<uint64_t>(f, "loop/collect_rng", {tasks, 4});
  const auto sim_rng = ReadVector<uint64_t>(f, "loop/sim_rng", {tasks, 4});
  const auto task_rng = ReadVector<uint64_t>(f, "loop/task_rng", {4});
  auto sim_params = ReadVector<double>(f, "loop/sim_params", {n});
  std::vector<EvalPoint> curve = ReadCurve(f, "loop", tests);
  const hsize_t per_eval = tests * config_.loop.eval_episodes;
  auto eval_returns = ReadRows(f, "loop/eval_returns", curve.size(), per_eval);
  const sim::BatchSimState sim_state = ReadSimState(f, "sim", *sim_);
  learner_->Load(f, "learner");
  rl_->Load(f, "replay");
  enc_->Load(f, "encoder_replay");
  if (sim_params != sim_params_) {  // the tasks' models, before the raw state
    sim_->SetParams(sim_params);
    sim_params_ = std::move(sim_params);
  }
  sim_->RestoreState(sim_state);
  UnpackStates(explore, explore_rng_);
  UnpackStates(collect, collect_rng_);
  UnpackStates(sim_rng, sim_rng_);
  UnpackStates(task_rng, std::span<Rng>(&task_rng_, 1));
  iteration_ = iteration;
  // rank 0 counts the run's env steps so far; every rank adds its own from here
  env_steps_ = env_steps;
  local_env_steps_ = comm_->rank() == 0 ? env_steps : 0;
  updates_ = updates;
  last_loss_ = last_loss;
  curve_ = std::move(curve);
  eval_returns_ = std::move(eval_returns);
}

}  // namespace apb::rl
