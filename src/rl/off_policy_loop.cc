#include "rl/off_policy_loop.h"

#include <chrono>
#include <cstdio>

#include "common/error.h"
#include "common/rate_window.h"
#include "rl/run_schedule.h"
#include "storage/state_sample.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

constexpr uint64_t kExploreStream = 0xe791'0000;
constexpr uint64_t kEvalSeedSalt = 0x5eed'e7a1'0000'0001ULL;

std::span<float> Flat(nn::RowMatrix& m) { return {m.data(), static_cast<size_t>(m.size())}; }

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

}  // namespace

void OffPolicyConfig::Validate() const {
  ValidateFields(*this, "off-policy run");
  if (block_episodes > 0 && block_updates == 0)
    throw Error("off-policy run: block_updates must be >= 1 when block_episodes is set");
}

namespace {

// This process's block of the learners; refuses more ranks than learners.
dist::Block LearnerBlock(const OffPolicyConfig& config, const dist::Communicator* comm) {
  const int64_t n = static_cast<int64_t>(config.params.size());
  if (comm == nullptr) return {0, n};
  if (comm->size() > n)
    throw Error("off-policy run: " + std::to_string(comm->size()) + " ranks for " +
                std::to_string(n) + " learners (tasks); run at most one rank per learner");
  return comm->BlockOf(n);
}

}  // namespace

LearnerDims LearnerDimsFor(const OffPolicyConfig& config, dist::Communicator* comm) {
  config.Validate();
  const dist::Block block = LearnerBlock(config, comm);
  const auto [obs_dim, act_dim] = sim::FamilyDims(config.family);
  return {.num_learners = static_cast<int>(block.size()),
          .obs_dim = obs_dim,
          .act_dim = act_dim,
          .seed = config.seed,
          .first_learner = static_cast<int>(block.lo),
          .total_learners = static_cast<int>(config.params.size()),
          .comm = comm};
}

OffPolicyLoop::OffPolicyLoop(const OffPolicyConfig& config,
                             std::unique_ptr<OffPolicyLearner> learner, dist::Communicator* comm)
    : config_(config), learner_(std::move(learner)), comm_(comm) {
  config_.Validate();
  APB_CHECK(learner_ != nullptr);
  block_ = LearnerBlock(config_, comm_);
  const int n = static_cast<int>(block_.size());
  const std::vector<double> params(config_.params.begin() + block_.lo,
                                   config_.params.begin() + block_.hi);
  const sim::SimOptions options{.never_terminate = config_.never_terminate};
  sim_ = std::make_unique<sim::BatchSim>(
      sim::BatchSimConfig{.family = config_.family,
                          .params = params,
                          .seed = config_.seed,
                          .first_env = static_cast<uint64_t>(block_.lo),
                          .num_threads = config_.num_threads,
                          .options = options});
  evaluator_ = std::make_unique<Evaluator>(
      config_.family, params, EvalProtocol{.episodes = config_.eval_episodes},
      config_.seed ^ kEvalSeedSalt, config_.num_threads, options, static_cast<int>(block_.lo));
  replay_ = std::make_unique<MultiTaskReplay>(n, config_.buffer_size, sim_->obs_dim(),
                                              sim_->act_dim());
  for (int k = 0; k < n; ++k)
    explore_rng_.emplace_back(config_.seed, kExploreStream + block_.lo + k);
  episodes_.assign(n, 0);
  block_start_.assign(n, 0);
  obs_.setZero(n, sim_->obs_dim());
  next_obs_.setZero(n, sim_->obs_dim());
  actions_.setZero(n, sim_->act_dim());
  learner_->Start(explore_rng_);
}

OffPolicyLoop::~OffPolicyLoop() = default;

void OffPolicyLoop::SelectActions() {
  const int n = sim_->num_envs(), da = sim_->act_dim();
  if (step_ < config_.start_steps) {
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < da; ++j)
        actions_(k, j) = static_cast<float>(explore_rng_[k].Uniform(-1.0, 1.0));
  } else {
    learner_->Explore(nn::View(obs_), explore_rng_, nn::View(actions_));
  }
}

void OffPolicyLoop::StepOnce() {
  const int n = sim_->num_envs(), ds = sim_->obs_dim(), da = sim_->act_dim();
  std::copy(sim_->obs().begin(), sim_->obs().end(), obs_.data());
  SelectActions();
  const auto sim_start = Clock::now();
  sim_->Step(Flat(actions_), n, da);
  sim_seconds_ += Seconds(sim_start);
  // the transition's next state is the final observation where an episode just ended
  for (int k = 0; k < n; ++k) {
    const bool ended = sim_->terminated()[k] || sim_->truncated()[k];
    const float* src = (ended ? sim_->final_obs() : sim_->obs()).data() + static_cast<size_t>(k) * ds;
    std::copy(src, src + ds, next_obs_.data() + static_cast<size_t>(k) * ds);
  }
  replay_->AddRows(Flat(obs_), Flat(actions_), sim_->rewards(), Flat(next_obs_),
                   sim_->terminated(), sim_->truncated());
  ++step_;
  if (transition_sink_) {
    TransitionRows rows;
    static_cast<StepRows&>(rows) = {n,           ds, da, Flat(obs_), Flat(actions_),
                                    sim_->rewards(), Flat(next_obs_), sim_->terminated(),
                                    sim_->truncated()};
    rows.step = step_;
    transition_sink_(rows);
  }
  const bool learning = step_ > config_.start_steps;
  if (learning && config_.block_episodes == 0) UpdateOnce();
  auto ended = [&](int k) { return sim_->terminated()[k] || sim_->truncated()[k]; };
  for (int k = 0; k < n; ++k) {
    if (!ended(k)) continue;
    ++episodes_[k];
    learner_->OnEpisodeEnd(k, episodes_[k], explore_rng_[k]);
  }
  if (config_.block_episodes > 0) {
    // a block ends once every learner has finished block_episodes more episodes
    bool block_done = true;
    for (int k = 0; k < n; ++k)
      block_done &= episodes_[k] - block_start_[k] >= config_.block_episodes;
    if (block_done) {
      if (learning)
        for (int u = 0; u < config_.block_updates; ++u) UpdateOnce();
      block_start_ = episodes_;
    }
  }
  // the next episodes act with what this step's updates left
  for (int k = 0; k < n; ++k)
    if (ended(k)) learner_->OnEpisodeStart(k, explore_rng_[k]);
}

void OffPolicyLoop::UpdateOnce() {
  last_loss_ = learner_->Update(*replay_);  // under MPI: of this rank's learners
  updates_ += static_cast<int64_t>(config_.params.size());
}

EvalPoint OffPolicyLoop::Evaluate() {
  EvalPoint point = evaluator_->Run(*learner_, step_);
  if (distributed()) {  // every rank's learners, in order, on every rank (as the checkpoint's)
    std::vector<double> all = comm_->GatherToRoot(point.returns);
    all.resize(config_.params.size());
    comm_->Broadcast(std::as_writable_bytes(std::span<double>(all)));
    point.returns = std::move(all);
  }
  return point;
}

void OffPolicyLoop::Run(const std::function<void(const RunProgress&)>& on_progress,
                        const std::function<void(const EvalPoint&)>& on_eval,
                        double progress_seconds) {
  // a block schedule alternates bursts of steps with long update phases (a minute or more at
  // the presets' sizes): over one minute the rates, and so the ETA, would swing between the two
  RateWindow rates(config_.block_episodes > 0 ? 300.0 : 60.0);
  rates.Add(0.0, {static_cast<double>(step_), static_cast<double>(updates_)});
  RunHooks hooks{
      .position = [&] { return step_; },
      .advance = [&] { StepOnce(); },
      .evaluate = AppendTo(curve_, [&] { return Evaluate(); }, on_eval),
      .checkpoint = checkpoint_hook_,
      .report = [&](double secs) {
        const std::vector<double> r =
            rates.Add(secs, {static_cast<double>(step_), static_cast<double>(updates_)});
        const RunProgress p{step_, config_.steps, secs, r[0], r[0] * sim_->num_envs(), r[1],
                            last_loss_, curve_.empty() ? nullptr : &curve_.back()};
        if (on_progress) on_progress(p);
      },
      .evaluate_first = step_ == 0};
  eval_seconds_ += RunOnSchedule({config_.steps, config_.eval_every, checkpoint_every_,
                                  progress_seconds, config_.num_threads},
                                 hooks);
}

void OffPolicyLoop::SavePolicy(const std::string& path) const {
  learner_->SavePolicy(path, config_.family, config_.params);
}

void OffPolicyLoop::WriteFinalFiles(const std::string& dir) const {
  constexpr int64_t kStatesPerTask = 500;
  storage::StateSample s;
  s.num_tasks = replay_->num_tasks();
  s.obs_dim = replay_->task(0).obs_dim();
  s.per_task = kStatesPerTask;
  for (int k = 0; k < replay_->num_tasks(); ++k)
    s.per_task = std::min(s.per_task, replay_->task(k).size());
  if (s.per_task == 0) return;
  for (int k = 0; k < replay_->num_tasks(); ++k) {
    const ReplayBuffer& b = replay_->task(k);
    for (int64_t i = 0; i < s.per_task; ++i) {
      const int64_t row = i * b.size() / s.per_task;  // evenly spaced over the stored states
      const auto obs = b.obs().subspan(row * s.obs_dim, s.obs_dim);
      s.states.insert(s.states.end(), obs.begin(), obs.end());
    }
  }
  if (distributed()) {
    // the buffers fill in lockstep, so every rank took the same count per task
    s.states = comm_->GatherToRoot(s.states);
    s.num_tasks = static_cast<int>(config_.params.size());
    if (comm_->rank() > 0) return;
  }
  storage::WriteStateSample(dir + "/replay_states.h5", s);
}

std::string OffPolicyLoop::TimingSummary() const {
  char line[512];
  std::snprintf(line, sizeof line, "simulation %.2f s, learning %.2f s (%s), evaluation %.2f s",
                sim_seconds_, learner_->LearningSeconds(), learner_->LearningStages().c_str(),
                eval_seconds_);
  return line;
}

}  // namespace apb::rl
