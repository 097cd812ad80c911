#include "rl/algos/pearl_loop.h"

#include <array>
#include <chrono>
#include <cstdio>

#include "common/error.h"
#include "rl/run_schedule.h"
#include "rl/test_episodes_file.h"
#include "sim/model.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

// per training task t: stream base + t
constexpr uint64_t kExploreStream = 0x9ea1'e000'0000;
constexpr uint64_t kCollectStream = 0x9ea1'c011'0000;
constexpr uint64_t kSimStream = 0x9ea1'5133'0000;
constexpr uint64_t kTaskStream = 0x9ea1'7a50;
constexpr uint64_t kEvalSeedSalt = 0x5eed'9ea1'0000'0001ULL;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

std::span<float> Flat(nn::RowMatrix& m) { return {m.data(), static_cast<size_t>(m.size())}; }

}  // namespace

void PearlLoopConfig::Validate() const {
  ValidateFields(*this, "pearl run");
  if (!test_family.empty()) sim::GetFamily(test_family);  // names the unknown family
}

void PearlRunConfig::Validate() const {
  loop.Validate();
  ValidateFields(pearl, "pearl");
  ValidateFields(sac, "sac");
}

PearlLoop::PearlLoop(const PearlRunConfig& config, dist::Communicator* comm)
    : config_(config),
      own_comm_(comm == nullptr ? dist::MakeLocalCommunicator() : nullptr),
      comm_(comm == nullptr ? own_comm_.get() : comm),
      task_rng_(config.loop.seed, kTaskStream) {
  config_.Validate();
  const PearlLoopConfig& c = config_.loop;
  const std::string& test_family = c.TestFamily();
  test_params_ = c.test_params.empty() ? sim::GetFamily(test_family).OodParams() : c.test_params;
  const auto [ds, da] = sim::FamilyDims(c.family);
  if (sim::FamilyDims(test_family) != std::pair{ds, da})
    throw Error("pearl run: test_family " + test_family + " has other observation or action "
                "widths than " + c.family);
  const int tasks = static_cast<int>(c.params.size());
  learner_ = std::make_unique<PearlLearner>(config_.pearl, config_.sac,
                                            PearlDims{ds, da, tasks, c.seed, comm_});
  const dist::Block block = learner_->block();
  const int n = std::min(c.tasks_per_iteration, tasks);
  const sim::SimOptions options{.never_terminate = c.never_terminate};
  sim_params_.assign(c.params.begin(), c.params.begin() + n);
  sim_ = std::make_unique<sim::BatchSim>(sim::BatchSimConfig{.family = c.family,
                                                             .params = sim_params_,
                                                             .seed = c.seed,
                                                             .num_threads = c.num_threads,
                                                             .options = options});
  rl_ = std::make_unique<MultiTaskReplay>(block.size(), c.buffer_size, ds, da);
  // whole episodes: a phase may overrun its budget by up to one episode
  encoder_capacity_ =
      std::max(c.initial_steps, c.prior_steps + c.posterior_steps) + sim_->horizon();
  enc_ = std::make_unique<MultiTaskReplay>(block.size(), encoder_capacity_, ds, da);
  for (int64_t t = block.lo; t < block.hi; ++t) {
    explore_rng_.emplace_back(c.seed, kExploreStream + t);
    collect_rng_.emplace_back(c.seed, kCollectStream + t);
    sim_rng_.emplace_back(c.seed, kSimStream + t);
  }
  env_rng_.resize(n);
  obs_.setZero(n, ds);
  actions_.setZero(n, da);
}

PearlLoop::~PearlLoop() = default;

void PearlLoop::ClearEncoderBuffer(int task) {
  enc_->mutable_task(task) = ReplayBuffer(encoder_capacity_, sim_->obs_dim(), sim_->act_dim());
}

void PearlLoop::UseTaskSimStreams(const std::vector<int>& tasks) {
  sim::BatchSimState state = sim_->SaveState();
  for (size_t e = 0; e < tasks.size(); ++e) {
    const auto words = sim_rng_[tasks[e]].State();
    std::copy(words.begin(), words.end(), state.rng.begin() + 4 * e);
  }
  sim_->RestoreState(state);
}

Rng PearlLoop::SimStream(int env) const {
  const sim::BatchSimState state = sim_->SaveState();
  std::array<uint64_t, 4> words;
  std::copy_n(state.rng.begin() + 4 * env, 4, words.begin());
  Rng rng;
  rng.SetState(words);
  return rng;
}

// A task's data depend on its own streams only: its env's stream is swapped in before the
// reset and taken back when its last episode ends, its exploration and z streams likewise;
// envs past `tasks` and finished ones step on with streams that are thrown away.
void PearlLoop::Collect(const std::vector<int>& tasks, int64_t steps, bool posterior,
                        bool into_encoder) {
  if (steps == 0 || tasks.empty()) return;
  const int n = sim_->num_envs(), m = static_cast<int>(tasks.size()), ds = sim_->obs_dim(),
            da = sim_->act_dim();
  APB_CHECK(m <= n);
  const int64_t lo = learner_->block().lo;
  std::vector<double> params(n, config_.loop.params[lo + tasks[0]]);  // idle envs repeat task 0
  for (int e = 0; e < m; ++e) params[e] = config_.loop.params[lo + tasks[e]];
  if (params != sim_params_) {
    sim_->SetParams(params);
    sim_params_ = params;
  }
  UseTaskSimStreams(tasks);
  sim_->Reset();
  for (int e = 0; e < n; ++e) {
    env_rng_[e] = e < m ? explore_rng_[tasks[e]] : Rng(config_.loop.seed, kExploreStream - 1 - e);
    if (e < m) learner_->SetPriorZ(e, n, collect_rng_[tasks[e]]);
  }
  std::vector<int64_t> count(m, 0);
  int active = m;
  std::vector<uint8_t> on(m, 1);
  while (active > 0) {
    std::copy(sim_->obs().begin(), sim_->obs().end(), obs_.data());
    learner_->Explore(nn::View(obs_), env_rng_, nn::View(actions_));
    const auto t0 = Clock::now();
    sim_->Step(Flat(actions_), n, da);
    sim_seconds_ += Seconds(t0);
    for (int e = 0; e < m; ++e) {
      if (!on[e]) continue;
      const int t = tasks[e];
      const bool term = sim_->terminated()[e], trunc = sim_->truncated()[e];
      const float* next = ((term || trunc) ? sim_->final_obs() : sim_->obs()).data() +
                          static_cast<size_t>(e) * ds;
      const std::span<const float> o(obs_.data() + static_cast<size_t>(e) * ds, ds);
      const std::span<const float> a(actions_.data() + static_cast<size_t>(e) * da, da);
      const std::span<const float> no(next, ds);
      rl_->mutable_task(t).Add(o, a, sim_->rewards()[e], no, term, trunc);
      if (into_encoder) enc_->mutable_task(t).Add(o, a, sim_->rewards()[e], no, term, trunc);
      ++count[e];
      ++local_env_steps_;
      if (!(term || trunc)) continue;
      if (count[e] >= steps) {
        on[e] = 0;
        --active;
        explore_rng_[t] = env_rng_[e];
        sim_rng_[t] = SimStream(e);
      } else if (posterior) {
        learner_->SetPosteriorZ(e, n, enc_->task(t), collect_rng_[t]);
      } else {
        learner_->SetPriorZ(e, n, collect_rng_[t]);
      }
    }
  }
}

void PearlLoop::Iterate() {
  const PearlLoopConfig& c = config_.loop;
  const int tasks = static_cast<int>(c.params.size()), n = sim_->num_envs();
  const dist::Block block = learner_->block();
  if (iteration_ == 0) {
    for (int t0 = 0; t0 < block.size(); t0 += n) {
      std::vector<int> group;
      for (int t = t0; t < std::min<int>(block.size(), t0 + n); ++t) group.push_back(t);
      Collect(group, c.initial_steps, false, true);
    }
  }
  // n distinct tasks (partial Fisher-Yates), so that they can share the lockstep batch; the
  // same draw on every rank, each collecting its own
  std::vector<int> order(tasks);
  for (int t = 0; t < tasks; ++t) order[t] = t;
  for (int i = 0; i < n; ++i)
    std::swap(order[i], order[i + static_cast<int>(task_rng_.Below(tasks - i))]);
  std::vector<int> mine;  // local indices
  for (int i = 0; i < n; ++i)
    if (order[i] >= block.lo && order[i] < block.hi) mine.push_back(order[i] - block.lo);
  for (int t : mine) ClearEncoderBuffer(t);
  Collect(mine, c.prior_steps, false, true);
  Collect(mine, c.posterior_steps, true, true);
  Collect(mine, c.extra_posterior_steps, true, false);
  for (int64_t s = 0; s < c.train_steps; ++s) {
    last_loss_ = learner_->Update(*rl_, *enc_);
    ++updates_;
  }
  CountEnvSteps();
  ++iteration_;
}

void PearlLoop::CountEnvSteps() {
  const double mine = static_cast<double>(local_env_steps_);  // exact below 2^53
  const std::vector<double> all = comm_->GatherToRoot(std::span(&mine, 1));
  if (comm_->rank() > 0) return;
  double sum = 0.0;
  for (double v : all) sum += v;
  env_steps_ = static_cast<int64_t>(sum);
}

namespace {

// A fresh evaluator each time: every evaluation starts its test environments from the same
// streams (as the learner's evaluation z streams do), so the one evaluation of a test-only run
// (TestPearlPolicy) is the same as the final one of the run that trained the policy.
PearlTestResult TestPearl(const PearlRunConfig& config, const std::vector<double>& test_params,
                          PearlLearner& learner, int64_t env_steps) {
  const PearlLoopConfig& c = config.loop;
  const std::string& test_family = c.TestFamily();
  Evaluator evaluator(test_family, test_params,
                      EvalProtocol{.episodes = c.eval_episodes, .mode = ActionMode::kDeterministic,
                                   .carry_context = true},
                      c.seed ^ kEvalSeedSalt, c.num_threads,
                      sim::SimOptions{.never_terminate = c.never_terminate});
  const EvalPoint all = evaluator.Run(learner, env_steps);
  PearlTestResult out{{env_steps, {}}, evaluator.episode_returns()};
  const size_t k = c.eval_episodes;
  for (size_t t = 0; t < all.returns.size(); ++t)
    out.last.returns.push_back(out.returns[t * k + k - 1]);
  return out;
}

}  // namespace

EvalPoint PearlLoop::Evaluate() {
  if (comm_->rank() > 0) return {env_steps_, {}};
  PearlTestResult test = TestPearl(config_, test_params_, *learner_, env_steps_);
  eval_returns_.push_back(std::move(test.returns));
  return test.last;
}

void PearlLoop::Run(const std::function<void(const RunProgress&)>& on_progress,
                    const std::function<void(const EvalPoint&)>& on_eval,
                    double progress_seconds) {
  const int64_t it0 = iteration_, env0 = env_steps_, up0 = updates_;
  const PearlLoopConfig& c = config_.loop;
  RunHooks hooks{
      .position = [&] { return iteration_; },
      .advance = [&] { Iterate(); },
      .evaluate = AppendTo(curve_, [&] { return Evaluate(); }, on_eval),
      .checkpoint = checkpoint_hook_,
      .report = [&](double seconds) {
        const double secs = std::max(seconds, 1e-9);
        const RunProgress p{iteration_, c.iterations, secs, (iteration_ - it0) / secs,
                            (env_steps_ - env0) / secs, (updates_ - up0) / secs, last_loss_,
                            curve_.empty() ? nullptr : &curve_.back()};
        if (on_progress) on_progress(p);
      },
      .evaluate_first = iteration_ == 0 && curve_.empty()};
  eval_seconds_ += RunOnSchedule(
      {c.iterations, c.eval_every, checkpoint_every_, progress_seconds, c.num_threads}, hooks);
}

// ---- files ----

void PearlLoop::SavePolicy(const std::string& path) const {
  learner_->SavePolicy(path, config_.loop.family, config_.loop.params,
                       PearlMetaTrainingToml(config_), env_steps_);
}

std::string PearlMetaTrainingToml(PearlRunConfig config) {
  config.loop.test_family.clear();
  config.loop.test_params.clear();
  config.loop.eval_episodes = PearlLoopConfig{}.eval_episodes;
  config.loop.num_threads = 0;
  return ConfigToToml(config, "the settings of an apb pearl meta-training");
}

PearlTestResult TestPearlPolicy(const PearlRunConfig& config, const std::string& policy) {
  config.Validate();
  const PearlLoopConfig& c = config.loop;
  const std::string& test_family = c.TestFamily();
  const std::vector<double> test_params =
      c.test_params.empty() ? sim::GetFamily(test_family).OodParams() : c.test_params;
  const auto [ds, da] = sim::FamilyDims(c.family);
  PearlLearner learner(config.pearl, config.sac,
                       PearlDims{ds, da, static_cast<int>(c.params.size()), c.seed, nullptr});
  const int64_t env_steps = learner.LoadActing(policy);
  return TestPearl(config, test_params, learner, env_steps);
}

void PearlLoop::WriteFinalFiles(const std::string& dir) const {
  const std::string& test_family = config_.loop.TestFamily();
  WriteTestEpisodesCsv(dir + "/adaptation.csv", curve_, test_params_, config_.loop.eval_episodes,
                       sim::GetFamily(test_family).Horizon(), eval_returns_, "pearl");
  learner_->SaveEncoder(dir + "/encoder.h5");
}

std::string PearlLoop::TimingSummary() const {
  char line[512];
  std::snprintf(line, sizeof line, "simulation %.2f s, learning %.2f s (%s), evaluation %.2f s",
                sim_seconds_, learner_->LearningSeconds(), learner_->LearningStages().c_str(),
                eval_seconds_);
  return line;
}

}  // namespace apb::rl
