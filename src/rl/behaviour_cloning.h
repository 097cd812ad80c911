// Behaviour cloning (apb.md §7): a deterministic policy fitted to demonstrated actions by MSE
// with Adam. APB-BC trains only the adapters g, h of a one-task policy on a frozen backbone
// loaded from a checkpoint; the full model is the same architecture, fan-in init, everything
// trainable. Evaluation rolls the result out for H_eval steps (longer than the demos'). This
// file builds the policy and checks the inputs; rl/algos/bc.h trains and evaluates it.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nn/apb_policy.h"
#include "storage/dataset.h"

namespace apb::rl {

// apb.md §7: 5e-4 walker-rand, 1e-4 hopper-rand, 1e-3 all others.
float BcLearningRate(const std::string& family);
// apb.md §5 policy initialisation coefficient: ant-dir 0.07, hopper-rand 0.1, walker-rand 0.01,
// others 0.001.
float AdapterInitScale(const std::string& family);

// Limits of the flags (and of widths read from files) that size allocations.
inline constexpr int kMaxBcBatch = 1 << 20;
inline constexpr int64_t kMaxBcUpdates = int64_t{1} << 32;
inline constexpr size_t kMaxBcLayers = 16;
inline constexpr int64_t kMaxBcWidth = 1 << 16;
inline constexpr int kMaxEvalEpisodes = 1 << 16;

struct BcConfig {
  std::string mode = "apb";        // "apb": frozen backbone, train g, h; "full": all trainable
  uint64_t seed = 0;
  int batch = 2048;                // minibatch rows
  int64_t updates = 20000;
  float learning_rate = 0.0f;      // 0: BcLearningRate(family)
  float init_scale = -1.0f;        // < 0: AdapterInitScale(family) (apb mode)
  int backbone_learner = 0;        // learner whose backbone a multi-learner policy file gives
  std::vector<int64_t> hidden = {256, 256};  // backbone widths (full mode, or the checkpoint's)
  void Validate() const;           // throws apb::Error naming the flag
};

// The policy to train, initialised for `config.mode`; `backbone_path` (apb mode) is an nn
// checkpoint whose entry "actor" holds an ApbPolicy with a "backbone" group (e.g. policy.h5).
std::unique_ptr<nn::ApbPolicy> MakeBcPolicy(const BcConfig& config, const std::string& family,
                                            int64_t obs_dim, int64_t act_dim,
                                            const std::string& backbone_path);

// Backbone widths recorded in a policy file ("policy_hidden"), else `fallback`; throws naming
// the file and attribute for anything but 1..kMaxBcLayers widths in 1..kMaxBcWidth.
std::vector<int64_t> CheckpointHidden(const std::string& path,
                                      const std::vector<int64_t>& fallback);

// Throws naming `what` (e.g. "demos.h5") unless family `family` with task parameter `param`
// exists and has these observation and action widths; returns the family's horizon.
int RequireFamilyDims(const std::string& family, double param, int64_t obs_dim,
                      int64_t act_dim, const std::string& what);

// MSE of the policy's actions on all of `demos` (same definition as the training loss).
double BcLoss(const nn::ApbPolicy& policy, const storage::Dataset& demos);

// Training (TrainBc) and evaluation (EvaluatePolicy): rl/algos/bc.h.

}  // namespace apb::rl
