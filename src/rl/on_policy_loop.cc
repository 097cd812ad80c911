#include "rl/on_policy_loop.h"

#include <chrono>
#include <cstdio>

#include "common/error.h"
#include "common/rate_window.h"
#include "rl/checkpoint_io.h"
#include "rl/run_schedule.h"
#include "rl/sim_state_file.h"
#include "rl/test_episodes_file.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

constexpr uint64_t kActionStream = 0x0b01'0000;
constexpr uint64_t kTaskStream = 0x7a5c'0001;
constexpr uint64_t kEvalSeedSalt = 0x5eed'e7a1'0000'0002ULL;
constexpr uint64_t kTestSeedSalt = 0x5eed'7e57'0000'0002ULL;
constexpr const char* kFormat = "apb-on-policy-checkpoint";
constexpr int64_t kFormatVersion = 1;

std::span<float> Flat(nn::RowMatrix& m) { return {m.data(), static_cast<size_t>(m.size())}; }

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

}  // namespace

void OnPolicyConfig::Validate() const {
  ValidateFields(*this, "on-policy run");
  if (!test_family.empty()) sim::GetFamily(test_family);  // names the unknown family
  if (!test_family.empty() && test_params.empty())
    throw Error("on-policy run: test_family " + test_family + " without test_params");
}

LearnerDims LearnerDimsFor(const OnPolicyConfig& config) {
  config.Validate();
  const auto [obs_dim, act_dim] = sim::FamilyDims(config.family);
  return {static_cast<int>(config.params.size()), obs_dim, act_dim, config.seed};
}

OnPolicyLoop::OnPolicyLoop(const OnPolicyConfig& config, std::unique_ptr<OnPolicyLearner> learner)
    : config_(config), learner_(std::move(learner)), task_rng_(config.seed, kTaskStream) {
  config_.Validate();
  APB_CHECK(learner_ != nullptr);
  task_params_ = config_.params;
  std::vector<double> env_params;
  for (double p : task_params_) env_params.insert(env_params.end(), config_.envs_per_learner, p);
  const sim::SimOptions options{.never_terminate = config_.never_terminate};
  sim_ = std::make_unique<sim::BatchSim>(sim::BatchSimConfig{.family = config_.family,
                                                             .params = env_params,
                                                             .seed = config_.seed,
                                                             .num_threads = config_.num_threads,
                                                             .options = options});
  evaluator_ = std::make_unique<Evaluator>(
      config_.family, config_.params,
      EvalProtocol{.episodes = config_.eval_episodes, .carry_context = learner_->carry_context()},
      config_.seed ^ kEvalSeedSalt, config_.num_threads, options);
  if (!config_.test_params.empty()) MakeTestEvaluator(options);
  const int n = sim_->num_envs();
  rollout_ = std::make_unique<RolloutStore>(n, config_.rollout_steps, sim_->obs_dim(),
                                            sim_->act_dim());
  for (int e = 0; e < n; ++e) action_rng_.emplace_back(config_.seed, kActionStream + e);
  obs_.setZero(n, sim_->obs_dim());
  next_obs_.setZero(n, sim_->obs_dim());
  actions_.setZero(n, sim_->act_dim());
  log_prob_.assign(n, 0.0f);
}

OnPolicyLoop::~OnPolicyLoop() = default;

void OnPolicyLoop::MakeTestEvaluator(const sim::SimOptions& options) {
  const std::string& family = config_.TestFamily();
  if (!learner_->one_policy_for_all_tasks())
    throw Error("on-policy run: test_params: this learner has networks per task, so it can be "
                "evaluated on its training tasks only");
  if (sim::FamilyDims(family) != sim::FamilyDims(config_.family))
    throw Error("on-policy run: test_family " + family + " has other observation or action "
                "widths than " + config_.family);
  const int episodes = config_.test_episodes > 0 ? config_.test_episodes : config_.eval_episodes;
  test_evaluator_ = std::make_unique<Evaluator>(
      family, config_.test_params,
      EvalProtocol{.episodes = episodes, .carry_context = learner_->carry_context()},
      config_.seed ^ kTestSeedSalt, config_.num_threads, options);
}

// Every learner gets a fresh task from the family's training distribution; its environments
// start new episodes of it.
void OnPolicyLoop::ResampleTasks() {
  const sim::TaskFamily& family = sim::GetFamily(config_.family);
  task_params_ = family.SampleTrainParams(static_cast<int>(task_params_.size()), task_rng_);
  std::vector<double> env_params;
  for (double p : task_params_) env_params.insert(env_params.end(), config_.envs_per_learner, p);
  sim_->SetParams(env_params);
}

void OnPolicyLoop::CollectRollout() {
  sim::BatchSim& sim = *sim_;
  const int n = sim.num_envs(), ds = sim.obs_dim(), da = sim.act_dim();
  rollout_->Clear();
  const int64_t steps = std::min(config_.rollout_steps, config_.steps - step_);
  for (int64_t t = 0; t < steps; ++t) {
    std::copy(sim.obs().begin(), sim.obs().end(), obs_.data());
    learner_->Sample(nn::View(obs_), action_rng_, nn::View(actions_), log_prob_);
    const auto sim_start = Clock::now();
    sim.Step(Flat(actions_), n, da);
    sim_seconds_ += Seconds(sim_start);
    for (int e = 0; e < n; ++e) {
      const bool ended = sim.terminated()[e] || sim.truncated()[e];
      const float* src = (ended ? sim.final_obs() : sim.obs()).data() + static_cast<size_t>(e) * ds;
      std::copy(src, src + ds, next_obs_.data() + static_cast<size_t>(e) * ds);
    }
    const StepRows rows{n, ds, da, Flat(obs_), Flat(actions_), sim.rewards(), Flat(next_obs_),
                        sim.terminated(), sim.truncated()};
    learner_->ObserveContext(rows);
    rollout_->Add(rows, log_prob_);
  }
  step_ += steps;
}

const RolloutStore& OnPolicyLoop::CollectAgain() {
  sim_->Reset();
  learner_->ResetContext(sim_->num_envs());
  CollectRollout();
  return *rollout_;
}

void OnPolicyLoop::Iterate() {
  if (config_.resample_tasks && iterations_ > 0) {
    ResampleTasks();  // SetParams restarts every episode
    learner_->ResetContext(sim_->num_envs());
  } else if (config_.reset_each_iteration) {
    sim_->Reset();
    learner_->ResetContext(sim_->num_envs());
  }
  CollectRollout();
  last_loss_ = learner_->UpdateWithRollouts(*rollout_, *this);
  ++iterations_;
}

EvalPoint OnPolicyLoop::Evaluate() {
  EvalPoint point = evaluator_->Run(*learner_, step_);
  if (learner_->carry_context()) eval_returns_.push_back(evaluator_->episode_returns());
  if (test_evaluator_) {
    test_evaluator_->Run(*learner_, step_);
    test_returns_.push_back(test_evaluator_->episode_returns());
  }
  return point;
}

void OnPolicyLoop::Run(const std::function<void(const RunProgress&)>& on_progress,
                       const std::function<void(const EvalPoint&)>& on_eval,
                       double progress_seconds) {
  // progress comes once per iteration, a minute or more at the presets' sizes: over one minute
  // the ETA would follow the last iteration alone and swing with the host's load
  RateWindow rates(300.0);
  rates.Add(0.0, {static_cast<double>(step_), static_cast<double>(iterations_)});
  RunHooks hooks{
      .position = [&] { return step_; },
      .advance = [&] { Iterate(); },
      .evaluate = AppendTo(curve_, [&] { return Evaluate(); }, on_eval),
      .checkpoint = checkpoint_hook_,
      .report = [&](double secs) {
        const std::vector<double> r =
            rates.Add(secs, {static_cast<double>(step_), static_cast<double>(iterations_)});
        const RunProgress p{step_, config_.steps, secs, r[0], r[0] * sim_->num_envs(),
                            r[1] * static_cast<double>(task_params_.size()), last_loss_,
                            curve_.empty() ? nullptr : &curve_.back()};
        if (on_progress) on_progress(p);
      },
      .evaluate_first = step_ == 0};
  eval_seconds_ += RunOnSchedule({config_.steps, config_.eval_every, checkpoint_every_,
                                  progress_seconds, config_.num_threads},
                                 hooks);
}

void OnPolicyLoop::SavePolicy(const std::string& path) const {
  learner_->SavePolicy(path, config_.family, config_.params);
}

void OnPolicyLoop::WriteFinalFiles(const std::string& dir) const {
  if (learner_->carry_context()) {
    WriteTestEpisodesCsv(dir + "/eval_episodes.csv", curve_, config_.params,
                         config_.eval_episodes, sim::GetFamily(config_.family).Horizon(),
                         eval_returns_, "on-policy run");
  }
  if (!test_evaluator_) return;
  const std::string& family = config_.TestFamily();
  WriteTestEpisodesCsv(dir + "/adaptation.csv", curve_, config_.test_params,
                       test_evaluator_->protocol().episodes, sim::GetFamily(family).Horizon(),
                       test_returns_, "on-policy run");
}

std::string OnPolicyLoop::TimingSummary() const {
  char line[512];
  std::snprintf(line, sizeof line,
                "simulation %.2f s, learning %.2f s (%s), evaluation %.2f s, %lld iterations",
                sim_seconds_, learner_->LearningSeconds(), learner_->LearningStages().c_str(),
                eval_seconds_, static_cast<long long>(iterations_));
  return line;
}

// ---- checkpoints ----
// Layout (format "apb-on-policy-checkpoint"; attributes run, identity, code_version):
//   loop/{step,iterations,last_loss} (1); loop/task_params (num_learners); loop/task_rng (4);
//   loop/action_rng (num_envs x 4); loop/curve_steps (m), loop/curve_returns (m x num_learners)
//   sim/..., eval/..., learner/...; a learner that carries its context: loop/eval_returns
//   (m x num_learners * eval episodes); with a test: test_eval/... and loop/test_returns
//   (m x test tasks * test episodes)
// Checkpoints fall between iterations, so the rollout store holds nothing to keep.

void OnPolicyLoop::SaveCheckpoint(const std::string& path, const RunDescription& run) const {
  SaveRunCheckpoint(path, std::string(kFormat), kFormatVersion, run, [&](h5::File& f) {
    WriteVector(f, "loop/step", std::vector<int64_t>{step_});
    WriteVector(f, "loop/iterations", std::vector<int64_t>{iterations_});
    WriteVector(f, "loop/last_loss", std::vector<double>{last_loss_});
    WriteVector(f, "loop/task_params", task_params_);
    WriteVector(f, "loop/task_rng", PackStates(std::span<const Rng>(&task_rng_, 1)));
    WriteVector(f, "loop/action_rng", PackStates(action_rng_), {action_rng_.size(), 4});
    WriteCurve(f, "loop", curve_, task_params_.size());
    WriteSimState(f, "sim", sim_->SaveState());
    evaluator_->Save(f, "eval");
    if (learner_->carry_context())
      WriteRows(f, "loop/eval_returns", eval_returns_, EvalRowWidth());
    if (test_evaluator_) {
      WriteRows(f, "loop/test_returns", test_returns_, TestRowWidth());
      test_evaluator_->Save(f, "test_eval");
    }
    learner_->Save(f, "learner");
  });
}

void OnPolicyLoop::LoadCheckpoint(const std::string& path, const RunDescription& run) {
  const h5::File f =
      OpenRunCheckpoint(path, kFormat, kFormatVersion, run, "not an on-policy run checkpoint");
  const hsize_t k = task_params_.size(), n = action_rng_.size();
  const int64_t step = ReadVector<int64_t>(f, "loop/step", {1})[0];
  const int64_t iterations = ReadVector<int64_t>(f, "loop/iterations", {1})[0];
  if (step < 0 || iterations < 0) f.Fail("loop/step", "negative counters (corrupt data)");
  if (step > config_.steps) {
    f.Fail("loop/step", "the checkpoint is at step " + std::to_string(step) +
                            ", past this run's budget of " + std::to_string(config_.steps));
  }
  const double last_loss = ReadVector<double>(f, "loop/last_loss", {1})[0];
  auto task_params = ReadVector<double>(f, "loop/task_params", {k});
  const auto task_rng = ReadVector<uint64_t>(f, "loop/task_rng", {4});
  const auto action_rng = ReadVector<uint64_t>(f, "loop/action_rng", {n, 4});
  std::vector<EvalPoint> curve = ReadCurve(f, "loop", k);
  const sim::BatchSimState sim_state = ReadSimState(f, "sim", *sim_);
  std::vector<std::vector<double>> eval_returns, test_returns;
  if (learner_->carry_context())
    eval_returns = ReadRows(f, "loop/eval_returns", curve.size(), EvalRowWidth());
  if (test_evaluator_) {
    test_returns = ReadRows(f, "loop/test_returns", curve.size(), TestRowWidth());
    test_evaluator_->Load(f, "test_eval");
  }
  learner_->Load(f, "learner");
  evaluator_->Load(f, "eval");
  if (task_params != task_params_) {  // the resampled tasks' models, before the raw state
    std::vector<double> env_params;
    for (double p : task_params) env_params.insert(env_params.end(), config_.envs_per_learner, p);
    sim_->SetParams(env_params);
  }
  sim_->RestoreState(sim_state);
  UnpackStates(task_rng, std::span<Rng>(&task_rng_, 1));
  UnpackStates(action_rng, action_rng_);
  task_params_ = std::move(task_params);
  step_ = step;
  iterations_ = iterations;
  last_loss_ = last_loss;
  curve_ = std::move(curve);
  eval_returns_ = std::move(eval_returns);
  test_returns_ = std::move(test_returns);
}

}  // namespace apb::rl
