#include "rl/algos/meta_dt_rollout.h"

#include <algorithm>
#include <string>

#include "common/error.h"
#include "rl/dt_segments.h"

namespace apb::rl {
namespace {

constexpr uint64_t kPromptStream = 0x3e7a'd700'0003ULL;

// The steps of the episode in progress: step u holds s_u, a_u, r_u, s_{u+1} once taken.
struct Episode {
  std::vector<float> obs, actions, rewards, next_obs, z;  // (steps x ds | da | 1 | ds | dz)
  std::vector<float> rtg;                                 // (steps) over the return scale
};

// The window of the h transitions before step t (zero-padded at the episode start).
void StepWindow(const Episode& e, int64_t t, int64_t h, int64_t ds, int64_t da,
                ContextWindows* w) {
  w->states.setZero(h, ds);
  w->actions.setZero(h, da);
  w->rewards.setZero(h, 1);
  for (int64_t j = 0; j < h; ++j) {
    const int64_t u = t - h + j;
    if (u < 0) continue;
    std::copy_n(&e.obs[u * ds], ds, w->states.row(j).data());
    std::copy_n(&e.actions[u * da], da, w->actions.row(j).data());
    w->rewards(j, 0) = e.rewards[u];
  }
}

// The last min(t + 1, K) steps up to step t as sequence 0 of seg (K rows, left-padded); the
// action of step t is not taken yet (zero; the causal mask hides it from its own prediction).
void StepSegment(const Episode& e, int64_t t, std::span<const float> mean,
                 std::span<const float> std, int64_t max_timestep, DtBatch* seg) {
  const int64_t K = seg->steps, ds = seg->states.cols(), da = seg->actions.cols(),
                dz = seg->contexts.cols(), len = std::min(t + 1, K);
  seg->states.setZero();
  seg->actions.setZero();
  seg->contexts.setZero();
  seg->returns_to_go.setZero();
  std::fill(seg->timesteps.begin(), seg->timesteps.end(), 0);
  std::fill(seg->mask.begin(), seg->mask.end(), 0);
  for (int64_t j = 0; j < len; ++j) {
    const int64_t u = t - len + 1 + j, r = K - len + j;
    for (int64_t c = 0; c < ds; ++c) seg->states(r, c) = (e.obs[u * ds + c] - mean[c]) / std[c];
    if (u < t) std::copy_n(&e.actions[u * da], da, seg->actions.row(r).data());
    std::copy_n(&e.z[u * dz], dz, seg->contexts.row(r).data());
    seg->returns_to_go(r, 0) = e.rtg[u];
    seg->timesteps[r] = static_cast<int32_t>(std::min(u, max_timestep - 1));
    seg->mask[r] = 1;
  }
}

void AppendEpisode(const Episode& e, bool terminated, storage::Dataset* history) {
  const int64_t steps = static_cast<int64_t>(e.rewards.size());
  history->episode_starts.push_back(history->size());
  history->observations.insert(history->observations.end(), e.obs.begin(), e.obs.end());
  history->actions.insert(history->actions.end(), e.actions.begin(), e.actions.end());
  history->rewards.insert(history->rewards.end(), e.rewards.begin(), e.rewards.end());
  history->next_observations.insert(history->next_observations.end(), e.next_obs.begin(),
                                    e.next_obs.end());
  for (int64_t u = 0; u < steps; ++u) {
    history->terminals.push_back(terminated && u + 1 == steps);
    history->timeouts.push_back(!terminated && u + 1 == steps);
  }
}

}  // namespace

MetaDtTestResult RunMetaDtTest(const nn::DecisionTransformer& dt, const MetaDtWorldModel& wm,
                               std::span<const float> state_mean, std::span<const float> state_std,
                               const MetaDtTestConfig& config, sim::BatchSim& sim) {
  const nn::DecisionTransformerConfig& dc = dt.config();
  const int64_t ds = dc.state_dim, da = dc.act_dim, dz = dc.context_dim, K = dc.horizon,
                k = dc.prompt_length, h = wm.config().context_horizon;
  if (sim.num_envs() != 1 || sim.obs_dim() != ds || sim.act_dim() != da)
    throw Error("meta-dt test: the simulator must be one environment of the model's obs/act "
                "widths (" + std::to_string(ds) + ", " + std::to_string(da) + ")");
  if (wm.config().context_dim != dz)
    throw Error("meta-dt test: the world model's z width differs from the transformer's");
  if (config.episodes < 1 || config.horizon < 0 || !(config.return_scale > 0))
    throw Error("meta-dt test: episodes >= 1, horizon >= 0 and return_scale > 0 are required");
  const int horizon = config.horizon > 0 ? std::min(config.horizon, sim.horizon()) : sim.horizon();
  MetaDtTestResult result;
  result.history.info.task_family = sim.config().family;
  result.history.info.task_param = sim.config().params.at(0);
  result.history.info.obs_dim = ds;
  result.history.info.act_dim = da;
  result.history.info.horizon = horizon;
  Rng rng(config.seed, kPromptStream);
  WorldModelCache step_cache = wm.MakeCache(1), history_cache = wm.MakeCache(256);
  nn::DtCache dt_cache = dt.MakeCache(1);
  DtBatch seg, prompt, one;
  seg.Resize(1, K, ds, dz, da);
  ContextWindows window;
  one.Resize(1, K, ds, dz, da);
  // prompts from a dataset or (self-guided) from the agent's own episodes so far
  auto sample_prompt = [&](const storage::Dataset& from) {
    DtSegmentSampler pool({&from}, {.horizon = K, .prompt_length = k, .context_horizon = h,
                                    .max_timestep = config.max_timestep,
                                    .return_scale = config.return_scale, .context_dim = dz});
    pool.SetStateNormalization(state_mean, state_std);
    AttachContexts(wm, history_cache, pool);
    pool.SamplePrompts(one, rng, &prompt);
  };
  for (int ep = 0; ep < config.episodes; ++ep) {
    const bool prompted = k > 0 && (ep > 0 || config.prompt_data != nullptr);
    if (prompted) sample_prompt(config.prompt_data ? *config.prompt_data : result.history);
    const nn::DtSegment prompt_view = prompt.View();
    sim.Reset();
    Episode e;
    double ret = 0;
    float g = static_cast<float>(config.target_return / config.return_scale);
    bool terminated = false;
    for (int64_t t = 0; t < horizon; ++t) {
      const std::span<const float> obs = sim.obs();
      e.obs.insert(e.obs.end(), obs.begin(), obs.begin() + ds);
      StepWindow(e, t, h, ds, da, &window);
      wm.Encode(window, 1, step_cache);
      const nn::ConstMatrixView z = wm.Z(step_cache);
      e.z.insert(e.z.end(), z.data, z.data + dz);
      e.rtg.push_back(g);
      StepSegment(e, t, state_mean, state_std, config.max_timestep, &seg);
      dt.Forward(seg.View(), prompted ? &prompt_view : nullptr, false, 0, dt_cache);
      const float* a = dt.Actions(dt_cache).Row(K - 1);
      e.actions.insert(e.actions.end(), a, a + da);
      sim.Step(std::span<const float>(a, da), 1, static_cast<int>(da));
      const float r = sim.rewards()[0];
      const bool ended = sim.terminated()[0] || sim.truncated()[0];
      const std::span<const float> next = ended ? sim.final_obs() : sim.obs();
      e.next_obs.insert(e.next_obs.end(), next.begin(), next.begin() + ds);
      e.rewards.push_back(r);
      ret += r;
      g -= static_cast<float>(r / config.return_scale);
      if (ended) {
        terminated = sim.terminated()[0] != 0;
        break;
      }
    }
    result.returns.push_back(ret);
    AppendEpisode(e, terminated, &result.history);
  }
  return result;
}

}  // namespace apb::rl
