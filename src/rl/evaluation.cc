#include "rl/evaluation.h"

#include <algorithm>

#include "rl/checkpoint_io.h"
#include "rl/sim_state_file.h"
#include "storage/hdf5.h"

namespace apb::rl {
namespace {

constexpr uint64_t kEvalActionStream = 0xe7a1'0000;

std::span<float> Flat(nn::RowMatrix& m) { return {m.data(), static_cast<size_t>(m.size())}; }

}  // namespace

double EvalPoint::Mean() const {
  double s = 0.0;
  for (double r : returns) s += r;
  return returns.empty() ? 0.0 : s / returns.size();
}

Evaluator::Evaluator(const std::string& family, const std::vector<double>& params,
                     const EvalProtocol& protocol, uint64_t seed, int num_threads,
                     const sim::SimOptions& options, int first_learner)
    : protocol_(protocol), num_learners_(static_cast<int>(params.size())) {
  if (protocol_.episodes < 1) throw Error("evaluation: episodes must be >= 1");
  if (protocol_.horizon < 0) throw Error("evaluation: horizon must be >= 0 (0: the family's)");
  if (protocol_.horizon > 0 && protocol_.carry_context)
    throw Error("evaluation: a horizon of its own needs side-by-side episodes");
  // side by side: learner k owns environments [k * episodes, (k + 1) * episodes)
  std::vector<double> env_params;
  const int per_learner = protocol_.carry_context ? 1 : protocol_.episodes;
  for (double p : params) env_params.insert(env_params.end(), per_learner, p);
  const uint64_t first_env = static_cast<uint64_t>(first_learner) * per_learner;
  sim_ = std::make_unique<sim::BatchSim>(sim::BatchSimConfig{.family = family,
                                                             .params = env_params,
                                                             .seed = seed,
                                                             .first_env = first_env,
                                                             .num_threads = num_threads,
                                                             .options = options});
  for (int e = 0; e < sim_->num_envs(); ++e)
    action_rng_.emplace_back(seed, kEvalActionStream + first_env + e);
  if (protocol_.horizon > sim_->horizon()) {
    throw Error("evaluation: horizon " + std::to_string(protocol_.horizon) + " exceeds " +
                family + "'s " + std::to_string(sim_->horizon()) + " steps");
  }
  obs_.setZero(sim_->num_envs(), sim_->obs_dim());
  next_obs_.setZero(sim_->num_envs(), sim_->obs_dim());
  actions_.setZero(sim_->num_envs(), sim_->act_dim());
  episode_returns_.assign(static_cast<size_t>(num_learners_) * protocol_.episodes, 0.0);
}

void Evaluator::StepOnce(EvalPolicy& policy, int64_t rows_per_learner) {
  sim::BatchSim& ev = *sim_;
  const int n = ev.num_envs(), ds = ev.obs_dim();
  std::copy(ev.obs().begin(), ev.obs().end(), obs_.data());
  policy.Act(nn::View(obs_), rows_per_learner, protocol_.mode, action_rng_, nn::View(actions_));
  ev.Step(Flat(actions_), n, ev.act_dim());
  for (int e = 0; e < n; ++e) {
    const bool ended = ev.terminated()[e] || ev.truncated()[e];
    const float* src = (ended ? ev.final_obs() : ev.obs()).data() + static_cast<size_t>(e) * ds;
    std::copy(src, src + ds, next_obs_.data() + static_cast<size_t>(e) * ds);
  }
  policy.ObserveContext({n, ds, ev.act_dim(), Flat(obs_), Flat(actions_), ev.rewards(),
                         Flat(next_obs_), ev.terminated(), ev.truncated()});
}

// Every environment runs one episode (cut at the protocol's horizon); all step until the last
// one ends.
void Evaluator::RunSideBySide(EvalPolicy& policy) {
  sim::BatchSim& ev = *sim_;
  std::vector<uint8_t> finished(ev.num_envs(), 0);
  int remaining = ev.num_envs();
  for (int t = 1; remaining > 0; ++t) {
    StepOnce(policy, protocol_.episodes);
    const bool cut = t == protocol_.horizon;
    for (int e = 0; e < ev.num_envs(); ++e) {
      if (finished[e]) continue;
      // env e is episode e % k of learner e / k
      if (ev.terminated()[e] || ev.truncated()[e]) {
        episode_returns_[e] = ev.episode_return()[e];
      } else if (cut) {
        episode_returns_[e] = ev.current_return()[e];
      } else {
        continue;
      }
      finished[e] = 1;
      --remaining;
    }
  }
}

// One environment per learner runs its episodes one after another.
void Evaluator::RunConsecutive(EvalPolicy& policy) {
  sim::BatchSim& ev = *sim_;
  const int k = protocol_.episodes;
  std::vector<int> done(num_learners_, 0);
  int remaining = num_learners_ * k;
  while (remaining > 0) {
    StepOnce(policy, 1);
    for (int e = 0; e < num_learners_; ++e) {
      if (done[e] == k || !(ev.terminated()[e] || ev.truncated()[e])) continue;
      episode_returns_[static_cast<size_t>(e) * k + done[e]++] = ev.episode_return()[e];
      --remaining;
    }
  }
}

EvalPoint Evaluator::Run(EvalPolicy& policy, int64_t step) {
  sim_->Reset();
  policy.ResetContext(sim_->num_envs());
  if (protocol_.carry_context) {
    RunConsecutive(policy);
  } else {
    RunSideBySide(policy);
  }
  const int k = protocol_.episodes;
  EvalPoint point;
  point.step = step;
  point.returns.assign(num_learners_, 0.0);
  for (size_t i = 0; i < episode_returns_.size(); ++i) point.returns[i / k] += episode_returns_[i] / k;
  return point;
}

void Evaluator::Save(h5::File& f, const std::string& group, bool envs_are_learners) const {
  WriteSimState(f, group + "/sim", sim_->SaveState(), envs_are_learners);
  const hsize_t n = action_rng_.size();
  WriteVector(f, group + "/action_rng", PackStates(action_rng_), {n, 4});
  if (envs_are_learners) {
    storage::MarkLearnerRows(f, group + "/action_rng");
  } else {
    storage::MarkRankZero(f, group + "/action_rng");
  }
}

void Evaluator::Load(const h5::File& f, const std::string& group) {
  const sim::BatchSimState s = ReadSimState(f, group + "/sim", *sim_);
  std::vector<uint64_t> rng(action_rng_.size() * 4);
  f.Read<uint64_t>(group + "/action_rng", {action_rng_.size(), 4}, std::span<uint64_t>(rng));
  sim_->RestoreState(s);
  UnpackStates(rng, action_rng_);
}

}  // namespace apb::rl
