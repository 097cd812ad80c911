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
  // checks the family and the parameter
  sim::BatchSim sim({.family = family, .params = {param}, .num_threads = 1});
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

}  // namespace apb::rl
