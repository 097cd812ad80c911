#include "rl/behaviour_cloning.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>

#include "common/error.h"
#include "common/rng.h"
#include "nn/adam.h"
#include "storage/param_checkpoint.h"
#include "sim/batch_sim.h"
#include "rl/collect.h"
#include "rl/policy_file.h"
#include "storage/hdf5.h"

namespace apb::rl {

float BcLearningRate(const std::string& family) {
  if (family.rfind("walker-rand", 0) == 0) return 5e-4f;
  if (family.rfind("hopper-rand", 0) == 0) return 1e-4f;
  return 1e-3f;
}

float AdapterInitScale(const std::string& family) {
  if (family == "ant-dir") return 0.07f;
  if (family.rfind("hopper-rand", 0) == 0) return 0.1f;
  if (family.rfind("walker-rand", 0) == 0) return 0.01f;
  return 0.001f;
}

void BcConfig::Validate() const {
  if (mode != "apb" && mode != "full") throw Error("bc: --mode must be apb or full, not " + mode);
  if (batch < 1 || batch > kMaxBcBatch)
    throw Error("bc: --batch must be in 1.." + std::to_string(kMaxBcBatch));
  if (updates < 1 || updates > kMaxBcUpdates)
    throw Error("bc: --updates must be in 1.." + std::to_string(kMaxBcUpdates));
  // NaN compares false with everything: it used to pass as "0, per family"
  if (!std::isfinite(learning_rate) || learning_rate < 0.0f)
    throw Error("bc: --lr must be finite and >= 0 (0: per family)");
  if (!std::isfinite(init_scale)) throw Error("bc: --init-scale must be finite (< 0: per family)");
  if (backbone_learner < 0) throw Error("bc: --backbone-learner must be >= 0");
  if (hidden.empty() || hidden.size() > kMaxBcLayers)
    throw Error("bc: --hidden needs 1.." + std::to_string(kMaxBcLayers) + " widths");
  for (int64_t h : hidden)
    if (h < 1 || h > kMaxBcWidth)
      throw Error("bc: --hidden widths must be in 1.." + std::to_string(kMaxBcWidth));
}

std::vector<int64_t> CheckpointHidden(const std::string& path,
                                      const std::vector<int64_t>& fallback) {
  const h5::File f = h5::File::OpenReadOnly(path);
  if (!f.HasAttribute("/", "policy_hidden")) return fallback;
  const std::string text = f.ReadStringAttribute("/", "policy_hidden");
  std::vector<int64_t> hidden;
  std::stringstream s(text);
  for (std::string item; std::getline(s, item, ',');) {
    int64_t width = 0;
    const auto [end, ec] = std::from_chars(item.data(), item.data() + item.size(), width);
    if (ec != std::errc() || end != item.data() + item.size() || width < 1 || width > kMaxBcWidth)
      f.Fail("/", "attribute 'policy_hidden' = '" + text + "' is not a list of widths in 1.." +
                      std::to_string(kMaxBcWidth));
    hidden.push_back(width);
  }
  if (hidden.empty() || hidden.size() > kMaxBcLayers || text.back() == ',')
    f.Fail("/", "attribute 'policy_hidden' = '" + text + "' is not 1.." +
                    std::to_string(kMaxBcLayers) + " comma-separated widths");
  return hidden;
}

int RequireFamilyDims(const std::string& family, double param, int64_t obs_dim,
                      int64_t act_dim, const std::string& what) {
  sim::BatchSim sim({family, {param}, 0, 1, {}, ""});  // checks the family and the parameter
  if (sim.obs_dim() != obs_dim || sim.act_dim() != act_dim)
    throw Error(what + " has obs_dim " + std::to_string(obs_dim) + ", act_dim " +
                std::to_string(act_dim) + ", but family " + family + " has " +
                std::to_string(sim.obs_dim()) + ", " + std::to_string(sim.act_dim()));
  return sim.horizon();
}

std::unique_ptr<nn::ApbPolicy> MakeBcPolicy(const BcConfig& config, const std::string& family,
                                            int64_t obs_dim, int64_t act_dim,
                                            const std::string& backbone_path) {
  config.Validate();
  nn::ApbPolicyConfig pc;
  pc.obs_dim = obs_dim;
  pc.act_dim = act_dim;
  pc.hidden = config.hidden;
  auto policy = std::make_unique<nn::ApbPolicy>(pc);
  Rng rng(config.seed, 0);
  if (config.mode == "full") {
    policy->InitBackboneFanIn(rng);
    policy->InitAdaptersFanIn(0, rng);
    return policy;
  }
  if (backbone_path.empty()) throw Error("bc: --mode apb needs --backbone");
  LoadBackboneInto(backbone_path, config.backbone_learner, policy.get());
  policy->params().SetFrozen(policy->backbone_group(), true);
  const float scale = config.init_scale >= 0.0f ? config.init_scale : AdapterInitScale(family);
  policy->InitAdaptersScaledNormal(0, scale, rng);
  return policy;
}

BcResult TrainBc(const storage::Dataset& demos, const BcConfig& config, nn::ApbPolicy* policy,
                 int64_t log_every) {
  config.Validate();
  const int64_t ds = demos.info.obs_dim, da = demos.info.act_dim, n = demos.size(), b = config.batch;
  if (n == 0) throw Error("bc: the demonstrations are empty");
  if (policy->config().obs_dim != ds || policy->config().act_dim != da)
    throw Error("bc: the demonstrations' obs/act dims do not match the policy");
  nn::AdamConfig ac;
  ac.learning_rate =
      config.learning_rate > 0.0f ? config.learning_rate : BcLearningRate(demos.info.task_family);
  nn::Adam adam(policy->params(), ac);
  nn::ApbPolicyCache cache = policy->MakeCache(b);
  nn::RowMatrix obs(b, ds), target(b, da), d_action(b, da);  // (b x ds), (b x da), (b x da)
  Rng rng(config.seed, 1);
  BcResult result;
  for (int64_t u = 0; u < config.updates; ++u) {
    for (int64_t r = 0; r < b; ++r) {
      const int64_t i = static_cast<int64_t>(rng.Below(n));
      std::copy_n(demos.observations.data() + i * ds, ds, obs.row(r).data());
      std::copy_n(demos.actions.data() + i * da, da, target.row(r).data());
    }
    policy->Forward(nn::View(obs), b, cache);
    const nn::ConstMatrixView a = policy->Action(cache, b);
    double loss = 0.0;
    for (int64_t k = 0; k < b * da; ++k) {
      const float diff = a.data[k] - target.data()[k];
      loss += double(diff) * diff;
      d_action.data()[k] = 2.0f * diff / static_cast<float>(b);
    }
    policy->params().ZeroGrad();
    policy->Backward(nn::View(obs), nn::View(d_action), b, 1.0f, cache);
    adam.Step(policy->params());
    if (u % log_every == 0 || u + 1 == config.updates) {
      result.steps.push_back(u);
      result.losses.push_back(loss / b);
    }
  }
  return result;
}

double BcLoss(const nn::ApbPolicy& policy, const storage::Dataset& demos) {
  const int64_t ds = demos.info.obs_dim, da = demos.info.act_dim, n = demos.size();
  const int64_t block = 4096;
  nn::ApbPolicyCache cache = policy.MakeCache(block);
  double sum = 0.0;
  for (int64_t r0 = 0; r0 < n; r0 += block) {
    const int64_t rows = std::min(block, n - r0);
    policy.Forward({demos.observations.data() + r0 * ds, rows, ds}, rows, cache);
    const nn::ConstMatrixView a = policy.Action(cache, rows);
    for (int64_t k = 0; k < rows * da; ++k) {
      const double diff = a.data[k] - demos.actions[r0 * da + k];
      sum += diff * diff;
    }
  }
  return n ? sum / n : 0.0;
}

std::vector<double> EvaluatePolicy(const nn::ApbPolicy& policy, const std::string& family,
                                   double param, int horizon, int episodes, uint64_t seed,
                                   int num_threads) {
  if (episodes < 1 || episodes > kMaxEvalEpisodes)
    throw Error("bc: --eval-episodes must be in 1.." + std::to_string(kMaxEvalEpisodes));
  if (num_threads < 0) throw Error("bc: --threads must be >= 0 (0: all cores)");
  sim::BatchSimConfig sc{family, std::vector<double>(episodes, param), seed, num_threads, {}, ""};
  sim::BatchSim sim(sc);
  if (horizon < 1 || horizon > sim.horizon())
    throw Error("bc: --eval-horizon must be in 1.." + std::to_string(sim.horizon()));
  const int n = sim.num_envs(), ds = sim.obs_dim(), da = sim.act_dim();
  // a policy of other widths would read past its action buffer in Step
  if (policy.config().obs_dim != ds || policy.config().act_dim != da || policy.config().num_tasks != 1)
    throw Error("bc: the policy (obs_dim " + std::to_string(policy.config().obs_dim) +
                ", act_dim " + std::to_string(policy.config().act_dim) +
                ") does not fit family " + family);
  nn::ApbPolicyCache cache = policy.MakeCache(n);
  std::vector<double> ret(n, 0.0);  // (episodes)
  std::vector<uint8_t> done(n, 0);  // (episodes)
  sim.Reset();
  for (int t = 0; t < horizon; ++t) {
    policy.Forward({sim.obs().data(), n, ds}, n, cache);
    const nn::ConstMatrixView a = policy.Action(cache, n);
    sim.Step({a.data, size_t(n) * da}, n, da);
    for (int e = 0; e < n; ++e) {
      if (done[e]) continue;
      ret[e] += sim.rewards()[e];
      done[e] = sim.terminated()[e] || sim.truncated()[e];
    }
  }
  return ret;
}

}  // namespace apb::rl
