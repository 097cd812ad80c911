#include "rl/td3_trainer.h"

#include <chrono>
#include <optional>

#include <oneapi/tbb/global_control.h>

#include "common/error.h"
#include "common/rate_window.h"
#include "rl/action_noise.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

constexpr uint64_t kExploreStream = 0xe791'0000;
constexpr uint64_t kEvalSeedSalt = 0x5eed'e7a1'0000'0001ULL;

std::span<float> Flat(nn::RowMatrix& m) { return {m.data(), static_cast<size_t>(m.size())}; }

}  // namespace

void Td3RunConfig::Validate() const {
  if (params.empty()) throw Error("td3 run: 'params' needs one task parameter per learner");
  if (steps < 1) throw Error("td3 run: steps must be >= 1");
  if (start_steps < 0) throw Error("td3 run: start_steps must be >= 0");
  if (!(expl_noise >= 0.0)) throw Error("td3 run: expl_noise must be >= 0");
  if (buffer_size < 1) throw Error("td3 run: buffer_size must be >= 1");
  if (eval_every < 1) throw Error("td3 run: eval_every must be >= 1");
  if (eval_episodes < 1) throw Error("td3 run: eval_episodes must be >= 1");
  if (num_threads < 0) throw Error("td3 run: num_threads must be >= 0");
  if (explore != "action" && explore != "param")
    throw Error("td3 run: explore must be 'action' or 'param', not '" + explore + "'");
  if (explore == "param") param_noise.Validate();
  reset.Validate();
  if (block_episodes < 0 || block_updates < 0)
    throw Error("td3 run: block_episodes and block_updates must be >= 0");
  if (block_episodes > 0 && block_updates == 0)
    throw Error("td3 run: block_updates must be >= 1 when block_episodes is set");
}

double EvalPoint::Mean() const {
  double s = 0.0;
  for (double r : returns) s += r;
  return returns.empty() ? 0.0 : s / returns.size();
}

Td3Trainer::Td3Trainer(const Td3RunConfig& config) : config_(config) {
  config_.Validate();
  const int n = static_cast<int>(config_.params.size());
  sim_ = std::make_unique<sim::BatchSim>(sim::BatchSimConfig{.family = config_.family,
                                                             .params = config_.params,
                                                             .seed = config_.seed,
                                                             .num_threads = config_.num_threads});
  std::vector<double> eval_params;  // grouped by learner, eval_episodes each
  for (double p : config_.params) eval_params.insert(eval_params.end(), config_.eval_episodes, p);
  eval_sim_ = std::make_unique<sim::BatchSim>(
      sim::BatchSimConfig{.family = config_.family,
                          .params = eval_params,
                          .seed = config_.seed ^ kEvalSeedSalt,
                          .num_threads = config_.num_threads});
  config_.td3.num_tasks = n;
  config_.td3.obs_dim = sim_->obs_dim();
  config_.td3.act_dim = sim_->act_dim();
  config_.td3.seed = config_.seed;
  td3_ = std::make_unique<Td3>(config_.td3);
  replay_ = std::make_unique<MultiTaskReplay>(n, config_.buffer_size, sim_->obs_dim(),
                                              sim_->act_dim());
  for (int k = 0; k < n; ++k) explore_rng_.emplace_back(config_.seed, kExploreStream + k);
  episodes_.assign(n, 0);
  block_start_.assign(n, 0);
  if (config_.explore == "param") {
    acting_ = std::make_unique<nn::ApbPolicy>(td3_->actor().config());
    nn::CopyParams(td3_->actor().params(), acting_->params());
    param_noise_ = std::make_unique<ParamNoise>(config_.param_noise, td3_->actor());
    for (int k = 0; k < n; ++k) param_noise_->Perturb(k, td3_->actor(), explore_rng_[k], acting_.get());
    acting_cache_ = acting_->MakeCache(n);
    constexpr int kAdaptRows = 64;
    adapt_batch_ = std::make_unique<StackedBatch>(n, kAdaptRows, sim_->obs_dim(), sim_->act_dim());
    adapt_clean_cache_ = td3_->actor().MakeCache(adapt_batch_->rows());
    adapt_noisy_cache_ = acting_->MakeCache(adapt_batch_->rows());
    for (int k = 0; k < n; ++k) adapt_rng_.emplace_back(config_.seed, kExploreStream + n + k);
  }
  obs_.setZero(n, sim_->obs_dim());
  next_obs_.setZero(n, sim_->obs_dim());
  actions_.setZero(n, sim_->act_dim());
  eval_actions_.setZero(static_cast<int64_t>(n) * config_.eval_episodes, sim_->act_dim());
}

void Td3Trainer::SelectActions() {
  const int n = sim_->num_envs(), da = sim_->act_dim();
  if (step_ < config_.start_steps) {
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < da; ++j)
        actions_(k, j) = static_cast<float>(explore_rng_[k].Uniform(-1.0, 1.0));
  } else if (acting_) {
    acting_->Forward(nn::View(obs_), 1, acting_cache_);
    const nn::ConstMatrixView a = acting_->Action(acting_cache_, n);
    std::copy_n(a.data, a.rows * a.cols, actions_.data());
  } else {
    td3_->Act(nn::View(obs_), 1, nn::View(actions_));
    AddGaussianActionNoise(config_.expl_noise, 1.0, n, da, explore_rng_,
                           {actions_.data(), static_cast<size_t>(n) * da});
  }
}

// Episode boundary of one learner: the periodic reset, then a fresh perturbation.
void Td3Trainer::OnEpisodeEnd(int k) {
  ++episodes_[k];
  const ResetConfig& reset = config_.reset;
  if (reset.every_episodes > 0 && episodes_[k] % reset.every_episodes == 0) {
    nn::ApbPolicy& actor = td3_->actor();
    ResetTaskGroup(reset, k, explore_rng_[k], &actor, &td3_->actor_adam());
    // the target restarts from the new parameters too
    const int group = GroupByName(actor.params(), reset.group);
    const auto src = actor.params().values();
    auto dst = td3_->actor_target().params().values();
    for (const SliceRange& r : TaskSlices(actor.params(), group, actor.config().num_tasks, k))
      std::copy_n(src.begin() + r.offset, r.size, dst.begin() + r.offset);
  }
  if (acting_) param_noise_->Perturb(k, td3_->actor(), explore_rng_[k], acting_.get());
}

// Plappert's rule: compare the clean and perturbed actions on states from the replay buffers.
void Td3Trainer::AdaptParamNoise() {
  replay_->SampleStacked(adapt_rng_, adapt_batch_.get());
  const nn::ConstMatrixView states{adapt_batch_->obs.data(), adapt_batch_->rows(),
                                   sim_->obs_dim()};
  td3_->actor().Forward(states, adapt_batch_->batch, adapt_clean_cache_);
  acting_->Forward(states, adapt_batch_->batch, adapt_noisy_cache_);
  param_noise_->Adapt(td3_->actor().Action(adapt_clean_cache_, adapt_batch_->rows()),
                      acting_->Action(adapt_noisy_cache_, adapt_batch_->rows()),
                      adapt_batch_->batch);
}

void Td3Trainer::StepOnce() {
  const int n = sim_->num_envs(), ds = sim_->obs_dim(), da = sim_->act_dim();
  std::copy(sim_->obs().begin(), sim_->obs().end(), obs_.data());
  SelectActions();
  const auto sim_start = Clock::now();
  sim_->Step({actions_.data(), static_cast<size_t>(n) * da}, n, da);
  sim_seconds_ += std::chrono::duration<double>(Clock::now() - sim_start).count();
  // the transition's next state is the final observation where an episode just ended
  for (int k = 0; k < n; ++k) {
    const bool ended = sim_->terminated()[k] || sim_->truncated()[k];
    const float* src = (ended ? sim_->final_obs() : sim_->obs()).data() + static_cast<size_t>(k) * ds;
    std::copy(src, src + ds, next_obs_.data() + static_cast<size_t>(k) * ds);
  }
  replay_->AddRows(Flat(obs_), Flat(actions_),
                   sim_->rewards(), Flat(next_obs_), sim_->terminated(),
                   sim_->truncated());
  ++step_;
  if (transition_sink_) {
    transition_sink_({step_, n, ds, da, Flat(obs_),
                      Flat(actions_), sim_->rewards(),
                      Flat(next_obs_), sim_->terminated(),
                      sim_->truncated()});
  }
  const bool learning = step_ > config_.start_steps;
  if (learning && config_.block_episodes == 0) UpdateOnce();
  for (int k = 0; k < n; ++k)
    if (sim_->terminated()[k] || sim_->truncated()[k]) OnEpisodeEnd(k);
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
}

void Td3Trainer::UpdateOnce() {
  last_critic_loss_ = td3_->Update(*replay_).critic_loss;
  updates_ += sim_->num_envs();
  if (acting_ && config_.param_noise.adaptive &&
      td3_->num_updates() % config_.param_noise.adapt_every == 0)
    AdaptParamNoise();
}

void Td3Trainer::PrepareActor(const std::function<void(nn::ApbPolicy&)>& change) {
  change(td3_->actor());
  nn::CopyParams(td3_->actor().params(), td3_->actor_target().params());
  if (acting_)
    for (int k = 0; k < sim_->num_envs(); ++k)
      param_noise_->Perturb(k, td3_->actor(), explore_rng_[k], acting_.get());
}

EvalPoint Td3Trainer::Evaluate() {
  sim::BatchSim& ev = *eval_sim_;
  const int n = sim_->num_envs(), k = config_.eval_episodes, da = ev.act_dim();
  ev.Reset();
  std::vector<double> first_return(ev.num_envs(), 0.0);
  std::vector<uint8_t> finished(ev.num_envs(), 0);
  int remaining = ev.num_envs();
  while (remaining > 0) {
    td3_->Act(nn::ConstMatrixView{ev.obs().data(), ev.num_envs(), ev.obs_dim()}, k,
              nn::View(eval_actions_));
    ev.Step(Flat(eval_actions_), ev.num_envs(), da);
    for (int e = 0; e < ev.num_envs(); ++e) {
      if (finished[e] || !(ev.terminated()[e] || ev.truncated()[e])) continue;
      finished[e] = 1;
      first_return[e] = ev.episode_return()[e];
      --remaining;
    }
  }
  EvalPoint point;
  point.step = step_;
  point.returns.assign(n, 0.0);
  for (int e = 0; e < ev.num_envs(); ++e) point.returns[e / k] += first_return[e] / k;
  return point;
}

void Td3Trainer::Run(const std::function<void(const Td3Progress&)>& on_progress,
                     const std::function<void(const EvalPoint&)>& on_eval,
                     double progress_seconds) {
  // num_threads bounds the learning as well as the simulator's arena
  std::optional<tbb::global_control> thread_limit;
  if (config_.num_threads > 0)
    thread_limit.emplace(tbb::global_control::max_allowed_parallelism, config_.num_threads);
  const auto t0 = Clock::now();
  auto last_report = t0;
  const int64_t step0 = step_;
  // a block schedule alternates bursts of steps with long update phases (a minute or more at
  // the presets' sizes): over one minute the rates, and so the ETA, would swing between the two
  RateWindow rates(config_.block_episodes > 0 ? 300.0 : 60.0);
  rates.Add(0.0, {static_cast<double>(step_), static_cast<double>(updates_)});
  auto report = [&] {
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    const std::vector<double> r =
        rates.Add(secs, {static_cast<double>(step_), static_cast<double>(updates_)});
    Td3Progress p{step_, config_.steps, secs, r[0], r[0] * sim_->num_envs(), r[1],
                  last_critic_loss_, curve_.empty() ? nullptr : &curve_.back()};
    if (on_progress) on_progress(p);
  };
  auto evaluate = [&] {
    const auto eval_start = Clock::now();
    curve_.push_back(Evaluate());
    eval_seconds_ += std::chrono::duration<double>(Clock::now() - eval_start).count();
    if (on_eval) on_eval(curve_.back());
  };
  if (step_ == 0) evaluate();
  while (step_ < config_.steps) {
    StepOnce();
    if (step_ % config_.eval_every == 0 || step_ == config_.steps) evaluate();
    if (checkpoint_every_ > 0 && step_ % checkpoint_every_ == 0 && checkpoint_hook_)
      checkpoint_hook_();
    if (std::chrono::duration<double>(Clock::now() - last_report).count() >= progress_seconds) {
      last_report = Clock::now();
      report();
    }
  }
  // the end state too, so that a finished run can be extended to a larger budget
  if (checkpoint_every_ > 0 && step_ > step0 && step_ % checkpoint_every_ != 0 && checkpoint_hook_)
    checkpoint_hook_();
  report();
}

}  // namespace apb::rl
