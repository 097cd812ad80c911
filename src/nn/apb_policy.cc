#include "nn/apb_policy.h"

#include <tbb/parallel_for.h>

#include <algorithm>

#include "dist/tree_sum.h"

namespace apb::nn {
namespace {

std::vector<int64_t> BackboneDims(const ApbPolicyConfig& c) {
  std::vector<int64_t> dims = {c.obs_dim};
  dims.insert(dims.end(), c.hidden.begin(), c.hidden.end());
  dims.push_back(c.act_dim);
  return dims;
}

const ApbPolicyConfig& Validated(const ApbPolicyConfig& c) {
  c.Validate();
  return c;
}

}  // namespace

void ApbPolicyConfig::Validate() const {
  if (num_tasks <= 0) throw Error("nn: ApbPolicyConfig.num_tasks must be positive");
  if (obs_dim <= 0 || act_dim <= 0) throw Error("nn: ApbPolicyConfig obs_dim/act_dim must be positive");
  for (int64_t h : hidden)
    if (h <= 0) throw Error("nn: ApbPolicyConfig.hidden widths must be positive");
}

ApbPolicy::ApbPolicy(const ApbPolicyConfig& config)
    : config_(Validated(config)),
      adapter_group_(params_.AddGroup("adapters")),
      backbone_group_(params_.AddGroup("backbone")),
      g_(params_, "g", config.num_tasks, config.obs_dim, config.obs_dim, adapter_group_),
      f_(params_, "f", config.shared_backbone ? 1 : config.num_tasks, BackboneDims(config),
         config.activation, Activation::kNone, backbone_group_),
      h_(params_, "h", config.num_tasks, config.act_dim, config.act_dim, adapter_group_) {
  params_.Allocate();
}

ApbPolicyCache ApbPolicy::MakeCache(int64_t max_rows) const {
  ApbPolicyCache c;
  c.capacity = max_rows;
  c.g_out.resize(max_rows, config_.obs_dim);
  c.f = f_.MakeCache(max_rows);
  c.action.resize(max_rows, config_.act_dim);
  c.d_pre.resize(max_rows, config_.act_dim);
  c.d_f.resize(max_rows, config_.act_dim);
  c.d_g.resize(max_rows, config_.obs_dim);
  return c;
}

void ApbPolicy::Forward(ConstMatrixView obs, int64_t rows_per_task,
                        ApbPolicyCache& cache) const {
  const int64_t rows = config_.num_tasks * rows_per_task;
  if (rows > cache.capacity) throw Error("nn: ApbPolicy rows exceed the cache capacity");
  MatrixView g_out = TopRows(cache.g_out, rows);
  MatrixView action = TopRows(cache.action, rows);
  g_.Forward(obs, rows_per_task, g_out);
  // shared: one task of `rows` rows, so one GEMM per layer over every task's rows
  f_.Forward(g_out, config_.shared_backbone ? rows : rows_per_task, cache.f);
  h_.Forward(f_.Output(cache.f, rows), rows_per_task, action);
  ActivationForward(Activation::kTanh, action.rows * action.cols, action.data, Exec::kParallel);
}

void ApbPolicy::ForwardRows(int task, ConstMatrixView obs, int64_t r0, int64_t n,
                            ApbPolicyCache& cache, Exec exec) const {
  if (r0 + n > cache.capacity) throw Error("nn: ApbPolicy rows exceed the cache capacity");
  MatrixView g_out = TopRows(cache.g_out, r0 + n);
  MatrixView action = TopRows(cache.action, r0 + n);
  g_.ForwardRows(task, obs, r0, n, g_out, exec);
  f_.ForwardRows(config_.shared_backbone ? 0 : task, g_out, r0, n, cache.f, exec);
  h_.ForwardRows(task, f_.Output(cache.f, r0 + n), r0, n, action, exec);
  ActivationForward(Activation::kTanh, n * action.cols, action.Row(r0), exec);
}

ConstMatrixView ApbPolicy::Action(const ApbPolicyCache& cache, int64_t rows) const {
  return TopRows(cache.action, rows);
}

void ApbPolicy::Backward(ConstMatrixView obs, ConstMatrixView d_action, int64_t rows_per_task,
                         float backbone_grad_scale, ApbPolicyCache& cache, MatrixView* d_obs) {
  const int64_t rows = config_.num_tasks * rows_per_task;
  if (rows > cache.capacity) throw Error("nn: ApbPolicy rows exceed the cache capacity");
  CheckShape("ApbPolicy d_action", d_action, rows, config_.act_dim);
  const bool adapters = !params_.frozen(adapter_group_);
  MatrixView d_pre = TopRows(cache.d_pre, rows);
  MatrixView d_f = TopRows(cache.d_f, rows);
  MatrixView d_g = TopRows(cache.d_g, rows);
  ActivationBackward(Activation::kTanh, rows * config_.act_dim, cache.action.data(),
                     d_action.data, d_pre.data, Exec::kParallel);
  h_.Backward(f_.Output(cache.f, rows), d_pre, rows_per_task, 1.0f, true, &d_f);
  // g needs the gradient at its output only if it trains or d_obs is wanted
  const bool need_d_g = adapters || d_obs != nullptr;
  if (config_.shared_backbone && config_.num_tasks > 1 && !params_.frozen(backbone_group_)) {
    BackboneBackwardByTask(d_f, rows_per_task, backbone_grad_scale, cache,
                           need_d_g ? &d_g : nullptr);
  } else {
    f_.Backward(TopRows(cache.g_out, rows), d_f, config_.shared_backbone ? rows : rows_per_task,
                cache.f, backbone_grad_scale, true, need_d_g ? &d_g : nullptr);
  }
  if (need_d_g) g_.Backward(obs, d_g, rows_per_task, 1.0f, true, d_obs);
}

// Each task's rows through f on one thread, its weight gradient into its own part; then the
// parts are reduced over the tree and added to the backbone's gradient.
void ApbPolicy::BackboneBackwardByTask(ConstMatrixView d_f, int64_t rows_per_task, float scale,
                                       ApbPolicyCache& cache, MatrixView* d_g) {
  const int n = config_.num_tasks;
  const std::span<float> grad = params_.grads(backbone_group_);
  const size_t begin = grad.data() - params_.grads().data(), len = grad.size();
  APB_CHECK(begin + len == static_cast<size_t>(params_.size()));
  task_grads_.resize(begin + n * len);
  summed_grad_.resize(len);
  std::fill(task_grads_.begin() + begin, task_grads_.end(), 0.0f);
  const ConstMatrixView g_out = TopRows(cache.g_out, n * rows_per_task);
  tbb::parallel_for(0, n, [&](int k) {
    std::span<float> grads(task_grads_.data() + k * len, params_.size());
    f_.BackwardRows(params_.values(), grads, 0, g_out, d_f, k * rows_per_task, rows_per_task,
                    cache.f, scale, true, d_g, Exec::kSerial);
  });
  const std::span<const float> parts(task_grads_.data() + begin, n * len);
  if (reducer_) {
    reducer_(parts, static_cast<int64_t>(len), summed_grad_);
  } else {
    dist::TreeSumRange(parts, 0, static_cast<int64_t>(len), 0, n, summed_grad_, sum_scratch_);
  }
  for (size_t i = 0; i < len; ++i) grad[i] += summed_grad_[i];
}

void ApbPolicy::InitBackboneFanIn(Rng& rng) {
  for (int k = 0; k < f_.num_tasks(); ++k) f_.InitFanInUniform(k, rng);
}

void ApbPolicy::InitAdaptersFanIn(int task, Rng& rng) {
  g_.InitFanInUniform(task, rng);
  h_.InitFanInUniform(task, rng);
}

void ApbPolicy::InitAdaptersScaledNormal(int task, float scale, Rng& rng) {
  g_.InitScaledNormal(task, scale, rng);
  h_.InitScaledNormal(task, scale, rng);
}

double ApbPolicy::ForwardFlops(int64_t rows) const {
  const double ds = config_.obs_dim, da = config_.act_dim;
  return f_.ForwardFlops(rows) + 2.0 * rows * (ds * ds + da * da);
}

}  // namespace apb::nn
