// OffPolicyLoop checkpoints. Layout (format "apb-run-checkpoint", attributes on "/": format,
// format_version, run, identity, code_version); every component writes its own group:
//   loop/{step,updates,last_loss}              scalars (1)
//   loop/{episodes,block_start} int64 (n); loop/explore_rng uint64 (n x 4)
//   loop/curve_steps int64 (m); loop/curve_returns double (m x n)
//   sim/...      the training environments (rl/sim_state_file.h)
//   eval/...     the evaluation environments and streams (Evaluator::Save)
//   replay/<k>/  learner k's replay buffer (MultiTaskReplay::Save)
//   learner/...  networks, optimisers, streams of the algorithm (OffPolicyLearner::Save)
// The loop's own part is read and checked before anything changes; the components then load
// in turn, and a failure among them leaves the loop unusable (the caller builds a new one).
// Learner-indexed state is marked (storage/learner_blocks.h): over MPI ranks each rank writes
// its part into memory and rank 0 merges the parts into the file one process would write;
// resuming, rank 0 cuts every rank's part out of that file, whatever the ranks that wrote it.
#include <sstream>

#include "common/error.h"
#include "rl/checkpoint_io.h"
#include "rl/off_policy_loop.h"
#include "rl/rank_checkpoint.h"
#include "rl/sim_state_file.h"
#include "storage/learner_blocks.h"

namespace apb::rl {
namespace {

constexpr const char* kFormat = "apb-run-checkpoint";
constexpr int64_t kFormatVersion = 2;

// The first line where two run identities differ, for the error message.
std::string FirstDifference(const std::string& a, const std::string& b) {
  std::istringstream sa(a), sb(b);
  std::string la, lb;
  while (true) {
    const bool more_a = static_cast<bool>(std::getline(sa, la));
    const bool more_b = static_cast<bool>(std::getline(sb, lb));
    if (!more_a) la.clear();
    if (!more_b) lb.clear();
    if (la != lb || (!more_a && !more_b)) break;
  }
  std::ostringstream out;
  out << "'" << la << "' in the checkpoint, '" << lb << "' now";
  return out.str();
}

void CheckHeader(const h5::File& f, const RunDescription& run) {
  const std::string format = f.ReadStringAttribute("/", "format");
  if (format != kFormat) f.Fail("/", "format '" + format + "' is not a run checkpoint");
  const int64_t version = f.ReadIntAttribute("/", "format_version");
  if (version != kFormatVersion) {
    f.Fail("/", "format_version " + std::to_string(version) + ", this build reads " +
                    std::to_string(kFormatVersion) + " (written by another version of apb)");
  }
  const std::string saved = f.ReadStringAttribute("/", "identity");
  if (saved != run.identity) {
    f.Fail("/", "written by a different run configuration: " +
                    FirstDifference(saved, run.identity));
  }
}

}  // namespace

void OffPolicyLoop::SaveCheckpoint(const std::string& path, const RunDescription& run) const {
  SaveRankCheckpoint(
      path, comm_, static_cast<int64_t>(config_.params.size()),
      [&](h5::File& f) { WriteRunHeader(f, std::string(kFormat), kFormatVersion, run); },
      [&](h5::File& f) { WriteState(f); });
}

void OffPolicyLoop::WriteState(h5::File& f) const {
  WriteVector(f, "loop/step", std::vector<int64_t>{step_});
  WriteVector(f, "loop/updates", std::vector<int64_t>{updates_});
  WriteVector(f, "loop/last_loss", std::vector<double>{last_loss_});
  storage::MarkRankZero(f, "loop/last_loss");
  WriteLearnerRows(f, "loop/episodes", episodes_);
  WriteLearnerRows(f, "loop/block_start", block_start_);
  const hsize_t n = episodes_.size();
  WriteLearnerRows(f, "loop/explore_rng", PackStates(explore_rng_), {n, 4});
  WriteCurve(f, "loop", curve_, config_.params.size());
  WriteSimState(f, "sim", sim_->SaveState());
  evaluator_->Save(f, "eval");
  replay_->Save(f, "replay");
  learner_->Save(f, "learner");
}

void OffPolicyLoop::LoadCheckpoint(const std::string& path, const RunDescription& run) {
  LoadRankCheckpoint(
      path, comm_, static_cast<int64_t>(config_.params.size()),
      [&](const h5::File& f) { CheckHeader(f, run); }, [&](const h5::File& f) { ReadState(f); });
}

void OffPolicyLoop::ReadState(const h5::File& f) {
  // the loop's own state, read and checked first
  const hsize_t n = episodes_.size();
  const int64_t step = ReadVector<int64_t>(f, "loop/step", {1})[0];
  const int64_t updates = ReadVector<int64_t>(f, "loop/updates", {1})[0];
  if (step < 0 || updates < 0) f.Fail("loop/step", "negative counters (corrupt data)");
  if (step > config_.steps) {
    f.Fail("loop/step", "the checkpoint is at step " + std::to_string(step) +
                            ", past this run's budget of " + std::to_string(config_.steps) +
                            " steps");
  }
  const double last_loss = ReadVector<double>(f, "loop/last_loss", {1})[0];
  auto episodes = ReadVector<int64_t>(f, "loop/episodes", {n});
  auto block_start = ReadVector<int64_t>(f, "loop/block_start", {n});
  const auto explore = ReadVector<uint64_t>(f, "loop/explore_rng", {n, 4});
  std::vector<EvalPoint> curve = ReadCurve(f, "loop", config_.params.size());
  const sim::BatchSimState train_sim = ReadSimState(f, "sim", *sim_);

  // then the components, each all-or-nothing for itself
  learner_->Load(f, "learner");
  replay_->Load(f, "replay");
  evaluator_->Load(f, "eval");
  sim_->RestoreState(train_sim);
  UnpackStates(explore, explore_rng_);
  step_ = step;
  updates_ = updates;
  last_loss_ = last_loss;
  episodes_ = std::move(episodes);
  block_start_ = std::move(block_start);
  curve_ = std::move(curve);
}

}  // namespace apb::rl
