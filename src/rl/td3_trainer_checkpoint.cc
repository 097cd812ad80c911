// Td3Trainer checkpoints. Layout (format "apb-run-checkpoint", attributes on "/": format,
// format_version, run, code_version):
//   nn/{actor,actor_target,critic,critic_target,acting}/...  nn checkpoint entries (with Adam)
//   trainer/{step,updates,num_updates,last_critic_loss}      scalars (1)
//   trainer/{episodes,block_start} int64 (n); trainer/frozen uint8 (actor groups)
//   rng/{explore,adapt,sample,noise}                         uint64 (n x 4)
//   param_noise/sigma                                        double (n)
//   curve/steps int64 (m); curve/returns double (m x n)
//   sim/{train,eval}/{data,rng,episode_steps,episode_sum,obs,instability_resets}
//   replay/<k>/{cursor (3: size, next, total),obs,action,reward,next_obs,terminated,truncated}
// Loading reads and checks everything before it changes the trainer's state, except that a
// failure in the last step (the network entries, themselves all-or-nothing) is not undone.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "storage/param_checkpoint.h"
#include "rl/td3_trainer.h"
#include "storage/hdf5.h"

namespace apb::rl {
namespace {

constexpr const char* kFormat = "apb-run-checkpoint";
constexpr int64_t kFormatVersion = 1;

using h5::Shape;

template <class T>
void WriteVector(h5::File& f, const std::string& name, const std::vector<T>& v, Shape shape = {}) {
  if (shape.empty()) shape = {v.size()};
  f.Write<T>(name, std::span<const T>(v), shape);
}

template <class T>
std::vector<T> ReadVector(const h5::File& f, const std::string& name, const Shape& shape) {
  size_t count = 1;
  for (hsize_t d : shape) count *= d;
  std::vector<T> v(count);
  f.Read<T>(name, shape, std::span<T>(v));
  return v;
}

void WriteSim(h5::File& f, const std::string& g, const sim::BatchSimState& s) {
  const hsize_t n = s.episode_steps.size();
  WriteVector(f, g + "/data", s.data, {n, static_cast<hsize_t>(s.data_bytes)});
  WriteVector(f, g + "/rng", s.rng, {n, 4});
  WriteVector(f, g + "/episode_steps", s.episode_steps);
  WriteVector(f, g + "/episode_sum", s.episode_sum);
  WriteVector(f, g + "/obs", s.obs, {n, s.obs.size() / n});
  WriteVector(f, g + "/instability_resets", s.instability_resets);
}

// Shapes come from the simulator that will receive the state; the per-environment size of the
// MuJoCo state from the file (RestoreState checks it against the simulator's).
sim::BatchSimState ReadSim(const h5::File& f, const std::string& g, const sim::BatchSim& into) {
  const hsize_t n = into.num_envs();
  const Shape data_shape = f.DatasetShape(g + "/data");
  if (data_shape.size() != 2 || data_shape[0] != n)
    f.Fail(g + "/data", "shape " + h5::ShapeString(data_shape) + ", expected " +
                            std::to_string(n) + " environments");
  sim::BatchSimState s;
  s.data_bytes = static_cast<int64_t>(data_shape[1]);
  s.data = ReadVector<uint8_t>(f, g + "/data", data_shape);
  s.rng = ReadVector<uint64_t>(f, g + "/rng", {n, 4});
  s.episode_steps = ReadVector<int32_t>(f, g + "/episode_steps", {n});
  s.episode_sum = ReadVector<double>(f, g + "/episode_sum", {n});
  s.obs = ReadVector<float>(f, g + "/obs", {n, static_cast<hsize_t>(into.obs_dim())});
  s.instability_resets = ReadVector<int64_t>(f, g + "/instability_resets", {n});
  return s;
}

// The networks of a run with their Adam states; `acting` (the perturbed copy) may be null.
std::vector<storage::CheckpointEntry> NetworkEntries(Td3& td3, nn::ApbPolicy* acting) {
  std::vector<storage::CheckpointEntry> entries = {
      {"nn/actor", &td3.actor().params(), &td3.actor_adam()},
      {"nn/actor_target", &td3.actor_target().params(), nullptr},
      {"nn/critic", &td3.critic().params(), &td3.critic_adam()},
      {"nn/critic_target", &td3.critic_target().params(), nullptr}};
  if (acting) entries.push_back({"nn/acting", &acting->params(), nullptr});
  return entries;
}

std::vector<uint8_t> FrozenFlags(const nn::ParamSet& p) {
  std::vector<uint8_t> frozen;
  for (const nn::GroupInfo& g : p.groups()) frozen.push_back(g.frozen ? 1 : 0);
  return frozen;
}

// The first line where two run descriptions differ, for the error message.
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

}  // namespace

void Td3Trainer::SaveCheckpoint(const std::string& path, const std::string& run) const {
  WriteAtomically(path, [&](const std::string& tmp) {
    h5::File f = h5::File::Create(tmp);
    f.WriteAttribute("/", "format", std::string(kFormat));
    f.WriteAttribute("/", "format_version", kFormatVersion);
    f.WriteAttribute("/", "run", run);
    f.WriteAttribute("/", "code_version", std::string(APB_VERSION));
    storage::WriteCheckpointEntries(f, NetworkEntries(*td3_, acting_.get()));

    WriteVector(f, "trainer/step", std::vector<int64_t>{step_});
    WriteVector(f, "trainer/updates", std::vector<int64_t>{updates_});
    WriteVector(f, "trainer/num_updates", std::vector<int64_t>{td3_->num_updates()});
    WriteVector(f, "trainer/last_critic_loss", std::vector<double>{last_critic_loss_});
    WriteVector(f, "trainer/episodes", episodes_);
    WriteVector(f, "trainer/block_start", block_start_);
    WriteVector(f, "trainer/frozen", FrozenFlags(td3_->actor().params()));
    const hsize_t n = episodes_.size();
    WriteVector(f, "rng/explore", PackStates(explore_rng_), {n, 4});
    WriteVector(f, "rng/sample", PackStates(td3_->sample_rngs()), {n, 4});
    WriteVector(f, "rng/noise", PackStates(td3_->noise_rngs()), {n, 4});
    if (param_noise_) {
      WriteVector(f, "rng/adapt", PackStates(adapt_rng_), {n, 4});
      std::vector<double> sigma;
      for (size_t k = 0; k < n; ++k) sigma.push_back(param_noise_->sigma(static_cast<int>(k)));
      WriteVector(f, "param_noise/sigma", sigma);
    }
    std::vector<int64_t> curve_steps;
    std::vector<double> curve_returns;
    for (const EvalPoint& p : curve_) {
      curve_steps.push_back(p.step);
      curve_returns.insert(curve_returns.end(), p.returns.begin(), p.returns.end());
    }
    WriteVector(f, "curve/steps", curve_steps);
    WriteVector(f, "curve/returns", curve_returns, {curve_.size(), n});
    WriteSim(f, "sim/train", sim_->SaveState());
    WriteSim(f, "sim/eval", eval_sim_->SaveState());
    for (int k = 0; k < replay_->num_tasks(); ++k) {
      const ReplayBuffer& b = replay_->task(k);
      const std::string g = "replay/" + std::to_string(k);
      const size_t rows = static_cast<size_t>(b.size());
      const hsize_t hr = rows, ds = b.obs_dim(), da = b.act_dim();
      WriteVector(f, g + "/cursor", std::vector<int64_t>{b.size(), b.next_index(), b.total_added()});
      f.Write<float>(g + "/obs", b.obs().first(rows * ds), {hr, ds});
      f.Write<float>(g + "/action", b.action().first(rows * da), {hr, da});
      f.Write<float>(g + "/reward", b.reward().first(rows), {hr});
      f.Write<float>(g + "/next_obs", b.next_obs().first(rows * ds), {hr, ds});
      f.Write<uint8_t>(g + "/terminated", b.terminated().first(rows), {hr});
      f.Write<uint8_t>(g + "/truncated", b.truncated().first(rows), {hr});
    }
  });
}

void Td3Trainer::LoadCheckpoint(const std::string& path, const std::string& run,
                                const std::function<std::string(const std::string&)>& identity) {
  if (!std::filesystem::exists(path)) throw Error("checkpoint: " + path + " not found");
  const h5::File f = h5::File::OpenReadOnly(path);
  const std::string format = f.ReadStringAttribute("/", "format");
  if (format != kFormat) f.Fail("/", "format '" + format + "' is not a run checkpoint");
  const int64_t version = f.ReadIntAttribute("/", "format_version");
  if (version != kFormatVersion) {
    f.Fail("/", "format_version " + std::to_string(version) + ", this build reads " +
                    std::to_string(kFormatVersion));
  }
  std::string saved_run = f.ReadStringAttribute("/", "run"), this_run = run;
  if (identity) {
    saved_run = identity(saved_run);
    this_run = identity(this_run);
  }
  if (saved_run != this_run) {
    f.Fail("/", "written by a different run configuration: " +
                    FirstDifference(saved_run, this_run));
  }
  const hsize_t n = episodes_.size();
  if (ReadVector<uint8_t>(f, "trainer/frozen", {td3_->actor().params().groups().size()}) !=
      FrozenFlags(td3_->actor().params())) {
    f.Fail("trainer/frozen", "the actor's frozen parameter groups differ from this run's");
  }

  // read and check everything first
  const int64_t step = ReadVector<int64_t>(f, "trainer/step", {1})[0];
  const int64_t updates = ReadVector<int64_t>(f, "trainer/updates", {1})[0];
  const int64_t num_updates = ReadVector<int64_t>(f, "trainer/num_updates", {1})[0];
  if (step < 0 || updates < 0 || num_updates < 0)
    f.Fail("trainer/step", "negative counters (corrupt data)");
  if (step > config_.steps) {
    f.Fail("trainer/step", "the checkpoint is at step " + std::to_string(step) +
                               ", past this run's budget of " + std::to_string(config_.steps) +
                               " steps");
  }
  const double last_loss = ReadVector<double>(f, "trainer/last_critic_loss", {1})[0];
  auto episodes = ReadVector<int64_t>(f, "trainer/episodes", {n});
  auto block_start = ReadVector<int64_t>(f, "trainer/block_start", {n});
  auto explore = ReadVector<uint64_t>(f, "rng/explore", {n, 4});
  auto sample = ReadVector<uint64_t>(f, "rng/sample", {n, 4});
  auto noise = ReadVector<uint64_t>(f, "rng/noise", {n, 4});
  std::vector<uint64_t> adapt;
  std::vector<double> sigma;
  if (param_noise_) {
    adapt = ReadVector<uint64_t>(f, "rng/adapt", {n, 4});
    sigma = ReadVector<double>(f, "param_noise/sigma", {n});
  }
  const Shape curve_shape = f.DatasetShape("curve/steps");
  if (curve_shape.size() != 1) f.Fail("curve/steps", "not a vector");
  const hsize_t m = curve_shape[0];
  const auto curve_steps = ReadVector<int64_t>(f, "curve/steps", {m});
  const auto curve_returns = ReadVector<double>(f, "curve/returns", {m, n});
  std::vector<EvalPoint> curve(m);
  for (hsize_t i = 0; i < m; ++i) {
    curve[i].step = curve_steps[i];
    curve[i].returns.assign(curve_returns.begin() + i * n, curve_returns.begin() + (i + 1) * n);
  }
  const sim::BatchSimState train_sim = ReadSim(f, "sim/train", *sim_);
  const sim::BatchSimState eval_sim = ReadSim(f, "sim/eval", *eval_sim_);
  struct Replay {
    std::vector<int64_t> cursor;
    std::vector<float> obs, action, reward, next_obs;
    std::vector<uint8_t> terminated, truncated;
  };
  std::vector<Replay> replay(n);
  for (hsize_t k = 0; k < n; ++k) {
    const ReplayBuffer& b = replay_->task(static_cast<int>(k));
    const std::string g = "replay/" + std::to_string(k);
    Replay& r = replay[k];
    r.cursor = ReadVector<int64_t>(f, g + "/cursor", {3});
    if (r.cursor[0] < 0 || r.cursor[0] > b.capacity())
      f.Fail(g + "/cursor", "size " + std::to_string(r.cursor[0]) + " outside the buffer's capacity");
    const hsize_t rows = r.cursor[0], ds = b.obs_dim(), da = b.act_dim();
    r.obs = ReadVector<float>(f, g + "/obs", {rows, ds});
    r.action = ReadVector<float>(f, g + "/action", {rows, da});
    r.reward = ReadVector<float>(f, g + "/reward", {rows});
    r.next_obs = ReadVector<float>(f, g + "/next_obs", {rows, ds});
    r.terminated = ReadVector<uint8_t>(f, g + "/terminated", {rows});
    r.truncated = ReadVector<uint8_t>(f, g + "/truncated", {rows});
  }

  // then apply
  storage::ReadCheckpointEntries(f, NetworkEntries(*td3_, acting_.get()));
  for (hsize_t k = 0; k < n; ++k) {
    Replay& r = replay[k];
    replay_->mutable_task(static_cast<int>(k))
        .Restore(r.cursor[0], r.cursor[1], r.cursor[2], r.obs, r.action, r.reward, r.next_obs,
                 r.terminated, r.truncated);
  }
  sim_->RestoreState(train_sim);
  eval_sim_->RestoreState(eval_sim);
  UnpackStates(explore, explore_rng_);
  UnpackStates(sample, td3_->sample_rngs());
  UnpackStates(noise, td3_->noise_rngs());
  if (param_noise_) {
    UnpackStates(adapt, adapt_rng_);
    for (hsize_t k = 0; k < n; ++k) param_noise_->set_sigma(static_cast<int>(k), sigma[k]);
  }
  step_ = step;
  updates_ = updates;
  td3_->set_num_updates(num_updates);
  last_critic_loss_ = last_loss;
  episodes_ = std::move(episodes);
  block_start_ = std::move(block_start);
  curve_ = std::move(curve);
}

}  // namespace apb::rl
