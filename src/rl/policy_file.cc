#include "rl/policy_file.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/error.h"
#include "storage/param_checkpoint.h"
#include "storage/hdf5.h"
#include "storage/hdf5_atomic.h"

namespace apb::rl {
namespace {

template <class T>
std::string Join(const std::vector<T>& v) {
  std::ostringstream s;
  s.precision(17);
  for (size_t i = 0; i < v.size(); ++i) s << (i ? "," : "") << v[i];
  return s.str();
}

template <class T>
std::vector<T> Split(const std::string& text, const h5::File& f, const std::string& attr) {
  std::vector<T> out;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    std::istringstream in(item);
    T v;
    if (!(in >> v) || !(in >> std::ws).eof())
      f.Fail("/", "attribute '" + attr + "' is not a list of numbers: " + text);
    out.push_back(v);
  }
  return out;
}

void CheckWithin(const h5::File& f, int64_t v, int64_t hi, const char* attr) {
  if (v < 1 || v > hi)
    f.Fail("/", std::string("attribute '") + attr + "' = " + std::to_string(v) +
                    " is outside 1.." + std::to_string(hi));
}

// The sizes and task parameters a policy file declares, each within the limits.
void CheckDeclared(const h5::File& f, int64_t num_tasks, int64_t obs_dim, int64_t act_dim,
                   const std::vector<int64_t>& hidden, const std::vector<double>& params) {
  CheckWithin(f, num_tasks, kMaxPolicyTasks, "policy_num_tasks");
  CheckWithin(f, obs_dim, kMaxPolicyWidth, "policy_obs_dim");
  CheckWithin(f, act_dim, kMaxPolicyWidth, "policy_act_dim");
  CheckWithin(f, static_cast<int64_t>(hidden.size()), kMaxPolicyLayers, "policy_hidden (layers)");
  for (int64_t h : hidden) CheckWithin(f, h, kMaxPolicyWidth, "policy_hidden");
  if (params.size() != static_cast<size_t>(num_tasks))
    f.Fail("/", "attribute 'task_params' has " + std::to_string(params.size()) +
                    " values for " + std::to_string(num_tasks) + " tasks");
  for (double p : params)
    if (!std::isfinite(p)) f.Fail("/", "attribute 'task_params' holds a non-finite value");
}

// Weights and biases of an MLP in -> hidden -> out.
long double MlpParams(int64_t in, const std::vector<int64_t>& hidden, int64_t out) {
  std::vector<int64_t> dims = {in};
  dims.insert(dims.end(), hidden.begin(), hidden.end());
  dims.push_back(out);
  long double n = 0;
  for (size_t l = 0; l + 1 < dims.size(); ++l) n += (dims[l] + 1.0L) * dims[l + 1];
  return n;
}

// All parameters (stored as float32) no more than the file can hold.
void CheckFits(const h5::File& f, long double params) {
  hsize_t file_size = 0;
  H5Fget_filesize(f.id(), &file_size);
  if (4 * params > file_size)
    f.Fail("/", "the configuration needs " + std::to_string(static_cast<double>(params)) +
                    " parameters, more than the file's " + std::to_string(file_size) +
                    " bytes can hold (corrupt attributes)");
}

// Sizes read from the file, checked before a policy of that size is allocated.
void CheckSizes(const h5::File& f, const PolicyInfo& info) {
  const nn::ApbPolicyConfig& c = info.config;
  CheckDeclared(f, c.num_tasks, c.obs_dim, c.act_dim, c.hidden, info.params);
  const long double tasks = c.num_tasks;
  CheckFits(f, MlpParams(c.obs_dim, c.hidden, c.act_dim) * (c.shared_backbone ? 1 : tasks) +
                   tasks * ((c.obs_dim + 1.0L) * c.obs_dim + (c.act_dim + 1.0L) * c.act_dim));
}

// The same for a learner's actor, an MLP obs -> hidden -> [mean | log_std] per task.
void CheckLearnerSizes(const h5::File& f, const LearnerPolicyInfo& info) {
  CheckDeclared(f, info.num_tasks, info.obs_dim, info.act_dim, info.hidden, info.params);
  CheckFits(f, MlpParams(info.obs_dim, info.hidden, 2 * info.act_dim) * info.num_tasks);
}

}  // namespace

void SavePolicy(const std::string& path, const nn::ApbPolicy& policy, const PolicyInfo& info) {
  nn::ParamSet& params = const_cast<nn::ParamSet&>(policy.params());  // only read
  const storage::CheckpointEntry entries[] = {{"actor", &params, nullptr}};
  h5::CreateAtomically(path, [&](h5::File& f) {
    storage::WriteCheckpointHeader(f);
    storage::WriteCheckpointEntries(f, entries);
    const nn::ApbPolicyConfig& c = policy.config();
    f.WriteAttribute("/", "policy_num_tasks", static_cast<int64_t>(c.num_tasks));
    f.WriteAttribute("/", "policy_obs_dim", c.obs_dim);
    f.WriteAttribute("/", "policy_act_dim", c.act_dim);
    f.WriteAttribute("/", "policy_hidden", Join(c.hidden));
    f.WriteAttribute("/", "policy_shared_backbone", static_cast<int64_t>(c.shared_backbone));
    f.WriteAttribute("/", "task_family", info.family);
    f.WriteAttribute("/", "task_params", Join(info.params));
  });
}

void SaveLearnerPolicy(const std::string& path, const nn::ParamSet& actor,
                       const LearnerPolicyInfo& info,
                       const std::function<void(h5::File&)>& more) {
  const storage::CheckpointEntry entries[] = {
      {"actor", &const_cast<nn::ParamSet&>(actor), nullptr}};  // only read
  h5::CreateAtomically(path, [&](h5::File& f) {
    storage::WriteCheckpointHeader(f);
    storage::WriteCheckpointEntries(f, entries);
    f.WriteAttribute("/", "policy_kind", info.kind);
    f.WriteAttribute("/", "policy_num_tasks", static_cast<int64_t>(info.num_tasks));
    f.WriteAttribute("/", "policy_obs_dim", info.obs_dim);
    f.WriteAttribute("/", "policy_act_dim", info.act_dim);
    f.WriteAttribute("/", "policy_hidden", Join(info.hidden));
    f.WriteAttribute("/", "task_family", info.family);
    f.WriteAttribute("/", "task_params", Join(info.params));
    if (more) more(f);
  });
}

LearnerPolicyInfo ReadLearnerPolicyInfo(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  if (H5Aexists(f.id(), "policy_kind") <= 0)
    f.Fail("/", "no attribute 'policy_kind': not a learner's policy file (apb sac), perhaps an "
                "APB/TD3 actor");
  LearnerPolicyInfo info;
  info.kind = f.ReadStringAttribute("/", "policy_kind");
  const int64_t tasks = f.ReadIntAttribute("/", "policy_num_tasks");
  info.obs_dim = f.ReadIntAttribute("/", "policy_obs_dim");
  info.act_dim = f.ReadIntAttribute("/", "policy_act_dim");
  info.hidden = Split<int64_t>(f.ReadStringAttribute("/", "policy_hidden"), f, "policy_hidden");
  info.family = f.ReadStringAttribute("/", "task_family");
  info.params = Split<double>(f.ReadStringAttribute("/", "task_params"), f, "task_params");
  CheckWithin(f, tasks, kMaxPolicyTasks, "policy_num_tasks");  // before the narrowing
  info.num_tasks = static_cast<int>(tasks);
  CheckLearnerSizes(f, info);
  return info;
}

bool IsLearnerPolicyFile(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  return H5Aexists(f.id(), "policy_kind") > 0;
}

void CopyTaskBlock(const nn::ParamSet& src, int task, int num_tasks, nn::ParamSet* dst) {
  APB_CHECK(task >= 0 && task < num_tasks);
  for (size_t i = 0; i < dst->tensors().size(); ++i) {
    const nn::TensorInfo& d = dst->tensors()[i];
    const int s = src.FindTensor(d.name);
    APB_CHECK(s >= 0);
    const nn::TensorInfo& si = src.tensors()[s];
    const int64_t offset = si.size == d.size ? 0 : task * d.size;
    APB_CHECK(si.size == d.size || si.size == d.size * num_tasks);
    std::copy_n(src.Value(s) + offset, d.size, dst->Value(static_cast<int>(i)));
  }
}

LoadedPolicy LoadPolicy(const std::string& path) {
  LoadedPolicy out;
  {
    h5::File f = h5::File::OpenReadOnly(path);
    // other learners' policy files (apb sac) name their kind
    if (H5Aexists(f.id(), "policy_kind") > 0) {
      f.Fail("/", "a '" + f.ReadStringAttribute("/", "policy_kind") +
                      "' policy, not an APB/TD3 actor");
    }
    nn::ApbPolicyConfig& c = out.info.config;
    const int64_t tasks = f.ReadIntAttribute("/", "policy_num_tasks");
    c.num_tasks = tasks >= 1 && tasks <= kMaxPolicyTasks ? static_cast<int>(tasks) : 0;
    c.obs_dim = f.ReadIntAttribute("/", "policy_obs_dim");
    c.act_dim = f.ReadIntAttribute("/", "policy_act_dim");
    c.hidden = Split<int64_t>(f.ReadStringAttribute("/", "policy_hidden"), f, "policy_hidden");
    c.shared_backbone = f.ReadIntAttribute("/", "policy_shared_backbone") != 0;
    out.info.family = f.ReadStringAttribute("/", "task_family");
    out.info.params = Split<double>(f.ReadStringAttribute("/", "task_params"), f, "task_params");
    CheckSizes(f, out.info);
    try {
      c.Validate();
    } catch (const Error& e) {
      f.Fail("/", std::string("bad policy configuration: ") + e.what());
    }
  }
  out.policy = std::make_unique<nn::ApbPolicy>(out.info.config);
  const storage::CheckpointEntry entries[] = {{"actor", &out.policy->params(), nullptr}};
  storage::LoadCheckpoint(path, entries);
  return out;
}

void LoadBackboneInto(const std::string& path, int learner, nn::ApbPolicy* policy) {
  bool policy_file = false;
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    policy_file = H5Aexists_by_name(f.id(), "/", "policy_num_tasks", H5P_DEFAULT) > 0;
  }
  std::unique_ptr<nn::ApbPolicy> owned;
  nn::ApbPolicy* src = nullptr;
  int src_task = 0;
  LoadedPolicy loaded;
  if (policy_file) {
    loaded = LoadPolicy(path);
    src = loaded.policy.get();
    const int backbones = src->f().num_tasks();
    if (learner < 0 || learner >= std::max(backbones, loaded.info.config.num_tasks))
      throw Error("policy " + path + ": no learner " + std::to_string(learner));
    src_task = backbones == 1 ? 0 : learner;
  } else {
    nn::ApbPolicyConfig one = policy->config();
    one.num_tasks = 1;
    owned = std::make_unique<nn::ApbPolicy>(one);
    const storage::CheckpointEntry entries[] = {{"actor", &owned->params(), nullptr}};
    storage::LoadCheckpoint(path, entries, {"backbone"});
    src = owned.get();
  }
  nn::Mlp& from = src->f();
  nn::Mlp& to = policy->f();
  if (from.dims() != to.dims())
    throw Error("policy " + path + ": backbone layer widths differ from the policy's");
  for (int k = 0; k < to.num_tasks(); ++k)
    for (int l = 0; l < to.num_layers(); ++l) {
      const nn::StackedAffine& a = from.layer(l);
      std::copy_n(a.Weight(src_task), a.in_dim() * a.out_dim(), to.layer(l).Weight(k));
      std::copy_n(a.Bias(src_task), a.out_dim(), to.layer(l).Bias(k));
    }
}

}  // namespace apb::rl
