#include "sim/batch_sim.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>

#include "common/error.h"
#include "sim/registry.h"

namespace apb::sim {
namespace {

// Warnings that make the step's result wrong: the state blew up (MuJoCo then resets the data
// itself, mid-step), or contacts/constraints overflowed the model's njmax/nconmax and were
// dropped.
bool HasBadStateWarning(const mjData& d) {
  return d.warning[mjWARN_BADQPOS].number > 0 || d.warning[mjWARN_BADQVEL].number > 0 ||
         d.warning[mjWARN_BADQACC].number > 0 || d.warning[mjWARN_CONTACTFULL].number > 0 ||
         d.warning[mjWARN_CNSTRFULL].number > 0;
}

bool AllFinite(const float* x, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

}  // namespace

void BatchSimConfig::Validate() const {
  const TaskFamily& f = GetFamily(family);  // throws with the list of valid names
  if (params.empty()) throw Error("BatchSim: 'params' is empty; give one task parameter per env");
  for (double p : params) f.ValidateParam(p);
  if (num_threads < 0) throw Error("BatchSim: num_threads must be >= 0 (0 = default)");
}

BatchSim::BatchSim(const BatchSimConfig& config) : config_(config) {
  config_.Validate();
  InstallMujocoHandlers();
  family_ = &GetFamily(config_.family);
  params_ = config_.params;
  num_envs_ = static_cast<int>(params_.size());
  nominal_ = config_.model_path.empty() ? LoadBundledModel(family_->ModelName())
                                        : LoadModel(config_.model_path);
  obs_dim_ = family_->ObsDim(*nominal_);
  act_dim_ = nominal_->nu;
  horizon_ = family_->Horizon();
  frame_skip_ = family_->FrameSkip();
  compute_contact_forces_ = config_.options.contact_forces && family_->UsesContactForces();

  AssignModels();
  for (int i = 0; i < num_envs_; ++i) {
    data_.push_back(MakeData(*env_model_[i]));
    rng_.emplace_back(config_.seed, config_.first_env + static_cast<uint64_t>(i));
  }
  episode_steps_.assign(num_envs_, 0);
  episode_sum_.assign(num_envs_, 0.0);
  ctrl_.assign(static_cast<size_t>(num_envs_) * act_dim_, 0.0);
  obs_.assign(static_cast<size_t>(num_envs_) * obs_dim_, 0.0f);
  final_obs_.assign(obs_.size(), 0.0f);
  reward_.assign(num_envs_, 0.0f);
  terminated_.assign(num_envs_, 0);
  truncated_.assign(num_envs_, 0);
  ended_return_.assign(num_envs_, 0.0);
  ended_length_.assign(num_envs_, 0);
  instability_resets_.assign(num_envs_, 0);
  arena_ = config_.num_threads > 0 ? std::make_unique<tbb::task_arena>(config_.num_threads)
                                   : std::make_unique<tbb::task_arena>();
  Reset();
}

BatchSim::~BatchSim() = default;

// Tasks that change dynamics get one model copy per distinct parameter (kept from before where
// the parameter was already in use); the others share the nominal model.
void BatchSim::AssignModels() {
  env_model_.assign(num_envs_, nominal_.get());
  if (!family_->ChangesDynamics()) return;
  std::map<double, ModelPtr> models;
  for (int i = 0; i < num_envs_; ++i) {
    auto [it, fresh] = models.emplace(params_[i], nullptr);
    if (fresh) {
      auto old = task_models_.find(params_[i]);
      if (old != task_models_.end()) {
        it->second = std::move(old->second);
      } else {
        it->second = CopyModel(*nominal_);
        family_->ApplyParam(params_[i], config_.options, *nominal_, it->second.get());
      }
    }
    env_model_[i] = it->second.get();
  }
  task_models_ = std::move(models);
}

void BatchSim::SetParams(std::span<const double> params) {
  if (params.size() != static_cast<size_t>(num_envs_)) {
    throw Error("BatchSim::SetParams(" + family_->Name() + "): " + std::to_string(params.size()) +
                " parameters for " + std::to_string(num_envs_) + " environments");
  }
  for (double p : params) family_->ValidateParam(p);
  params_.assign(params.begin(), params.end());
  config_.params = params_;
  AssignModels();  // every copy of the nominal model has its sizes, so the mjData stay valid
  Reset();
}

void BatchSim::Reset() {
  arena_->execute([&] {
    tbb::parallel_for(0, num_envs_, [&](int i) { ResetEnv(i); });
  });
  std::fill(terminated_.begin(), terminated_.end(), 0);
  std::fill(truncated_.begin(), truncated_.end(), 0);
  std::fill(reward_.begin(), reward_.end(), 0.0f);
}

void BatchSim::Step(std::span<const float> actions, int rows, int cols) {
  if (rows != num_envs_ || cols != act_dim_ ||
      actions.size() != static_cast<size_t>(rows) * cols) {
    std::ostringstream msg;
    msg << "BatchSim::Step(" << family_->Name() << "): action matrix is " << rows << " x " << cols
        << " (" << actions.size() << " values); expected " << num_envs_ << " x " << act_dim_;
    throw Error(msg.str());
  }
  for (size_t k = 0; k < actions.size(); ++k) {
    if (!std::isfinite(actions[k])) {
      std::ostringstream msg;
      msg << "BatchSim::Step(" << family_->Name() << "): action of env " << k / cols
          << ", dimension " << k % cols << " is " << actions[k] << " (not finite)";
      throw Error(msg.str());
    }
  }
  arena_->execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, num_envs_), [&](const tbb::blocked_range<int>& r) {
      for (int i = r.begin(); i < r.end(); ++i) StepEnv(i, actions);
    });
  });
}

void BatchSim::StepEnv(int env, std::span<const float> actions) {
  const mjModel& m = *env_model_[env];
  mjData& d = *data_[env];
  double* ctrl = &ctrl_[static_cast<size_t>(env) * act_dim_];
  for (int j = 0; j < act_dim_; ++j) {
    const double a = actions[static_cast<size_t>(env) * act_dim_ + j];
    ctrl[j] = m.actuator_ctrllimited[j]
                  ? std::clamp(a, m.actuator_ctrlrange[2 * j], m.actuator_ctrlrange[2 * j + 1])
                  : a;
    d.ctrl[j] = ctrl[j];
  }
  const PreStep before = family_->BeforeStep(m, d);
  for (int k = 0; k < frame_skip_; ++k) mj_step(&m, &d);
  if (compute_contact_forces_) mj_rnePostConstraint(&m, &d);

  float* obs_row = &obs_[static_cast<size_t>(env) * obs_dim_];
  float* final_row = &final_obs_[static_cast<size_t>(env) * obs_dim_];
  const double dt = m.opt.timestep * frame_skip_;
  const double r = HasBadStateWarning(d)
                       ? NAN
                       : family_->Reward(m, d, before, {ctrl, static_cast<size_t>(act_dim_)},
                                         params_[env], dt);
  const bool term =
      std::isfinite(r) && !config_.options.never_terminate && family_->Terminated(m, d);
  const bool trunc = !term && episode_steps_[env] + 1 >= horizon_;
  // observe into final_row first, so a bad observation never overwrites the last good one
  if (std::isfinite(r)) Observe(env, final_row);
  if (!std::isfinite(r) || !AllFinite(final_row, obs_dim_)) {
    // blow-up: end the episode as truncated with reward 0, keeping the last good observation
    ++instability_resets_[env];
    std::copy(obs_row, obs_row + obs_dim_, final_row);
    EndEpisode(env, 0.0, /*term=*/false, /*trunc=*/true);
    return;
  }
  episode_steps_[env] += 1;
  episode_sum_[env] += r;
  if (term || trunc) {
    EndEpisode(env, r, term, trunc);
    return;
  }
  std::copy(final_row, final_row + obs_dim_, obs_row);
  reward_[env] = static_cast<float>(r);
  terminated_[env] = truncated_[env] = 0;
}

void BatchSim::EndEpisode(int env, double reward, bool term, bool trunc) {
  reward_[env] = static_cast<float>(reward);
  terminated_[env] = term;
  truncated_[env] = trunc;
  ended_return_[env] = episode_sum_[env];
  ended_length_[env] = episode_steps_[env];
  ResetEnv(env);
}

void BatchSim::ResetEnv(int env) {
  const mjModel& m = *env_model_[env];
  mjData& d = *data_[env];
  mj_resetData(&m, &d);  // also clears the warning counters
  family_->ResetState(m, rng_[env], &d);
  episode_steps_[env] = 0;
  episode_sum_[env] = 0.0;
  Reobserve(env);
}

void BatchSim::Reobserve(int env) {
  const mjModel& m = *env_model_[env];
  mjData& d = *data_[env];
  mj_forward(&m, &d);
  if (compute_contact_forces_) mj_rnePostConstraint(&m, &d);
  Observe(env, &obs_[static_cast<size_t>(env) * obs_dim_]);
}

void BatchSim::Observe(int env, float* out) const {
  family_->Observe(*env_model_[env], *data_[env], {out, static_cast<size_t>(obs_dim_)});
}

int64_t BatchSim::total_instability_resets() const {
  int64_t total = 0;
  for (int64_t n : instability_resets_) total += n;
  return total;
}

}  // namespace apb::sim
