// A trained policy on disk: the actor's parameters (nn checkpoint entry "actor") plus what is
// needed to rebuild it and to know what it was trained on. `apb td3` writes DIR/policy.h5;
// `apb collect` and behaviour cloning read it.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nn/apb_policy.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

// Limits of the sizes a policy file may declare (LoadPolicy checks them before allocating).
inline constexpr int64_t kMaxPolicyTasks = 1 << 16;
inline constexpr int64_t kMaxPolicyWidth = 1 << 16;
inline constexpr int64_t kMaxPolicyLayers = 16;

struct PolicyInfo {
  nn::ApbPolicyConfig config;  // num_tasks, obs_dim, act_dim, hidden, shared_backbone
  std::string family;
  std::vector<double> params;  // the task parameter of each of its num_tasks tasks
};

void SavePolicy(const std::string& path, const nn::ApbPolicy& policy, const PolicyInfo& info);

// The policy file of another learner (apb sac, VPG): its actor's parameters as entry "actor",
// its kind ("policy_kind", which LoadPolicy refuses by name) and what it was trained on.
struct LearnerPolicyInfo {
  std::string kind;  // e.g. "sac-tanh-gaussian"
  int num_tasks = 1;
  int64_t obs_dim = 0, act_dim = 0;
  std::vector<int64_t> hidden;
  std::string family;
  std::vector<double> params;  // the task parameter of each of its num_tasks tasks
};
// `more`, if given, writes what else the policy needs to act into the open file (VariBAD: its
// belief encoder and input normalisers).
void SaveLearnerPolicy(const std::string& path, const nn::ParamSet& actor,
                       const LearnerPolicyInfo& info,
                       const std::function<void(h5::File&)>& more = {});
// The attributes of such a file, sizes checked against the limits below and the file's size;
// throws apb::Error naming the file if it has no policy_kind (an APB/TD3 actor's file) or a
// bad attribute.
LearnerPolicyInfo ReadLearnerPolicyInfo(const std::string& path);
// Whether `path` is such a file (it has a policy_kind); throws naming it if it cannot be opened.
bool IsLearnerPolicyFile(const std::string& path);

// Copies task `task`'s block of every tensor of `src` (a ParamSet of num_tasks tasks) into the
// tensor of the same name of `dst` (one task): stacked (num_tasks x ...) tensors by task block,
// tensors of dst's size (shared ones) whole.
void CopyTaskBlock(const nn::ParamSet& src, int task, int num_tasks, nn::ParamSet* dst);

struct LoadedPolicy {
  PolicyInfo info;
  std::unique_ptr<nn::ApbPolicy> policy;
};

// Throws apb::Error naming the file and the missing or bad attribute/dataset; sizes are
// checked against the limits above and the file's size before the policy is allocated.
LoadedPolicy LoadPolicy(const std::string& path);

// Copies a file's backbone into every task of `policy` (shared or one per task). The file is
// a policy file — its shared backbone, or learner `learner`'s own when it holds independent
// learners — or any nn checkpoint whose "actor" entry has a "backbone" group. Throws
// apb::Error naming the file if the learner or the layer widths do not fit.
void LoadBackboneInto(const std::string& path, int learner, nn::ApbPolicy* policy);

}  // namespace apb::rl
