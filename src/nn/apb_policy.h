// The APB policy for num_tasks tasks at once (apb.md §2): a = tanh(h_k(f(g_k(s)))), with
// per-task adapters g_k (obs_dim -> obs_dim) and h_k (act_dim -> act_dim) in group "adapters"
// and one shared backbone f (obs_dim -> hidden... -> act_dim, ReLU) in group "backbone".
// f runs as one GEMM per layer over all tasks' stacked rows; g and h are grouped GEMMs.
// The TD3 baseline is the same network with every group trainable.
//
// The shared backbone's weight gradient over several tasks is a sum of per-task partial
// gradients over a fixed tree (dist/tree_sum.h), not one GEMM over all rows: a run whose tasks
// are split over processes (dist/communicator.h) then adds the same floats in the same order
// as one process, and both give the same bits.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "nn/mlp.h"
#include "nn/params.h"
#include "nn/stacked_affine.h"
#include "nn/tensor.h"

namespace apb::nn {

struct ApbPolicyConfig {
  int num_tasks = 1;
  int64_t obs_dim = 0;
  int64_t act_dim = 0;
  std::vector<int64_t> hidden = {256, 256};   // backbone hidden widths
  Activation activation = Activation::kRelu;  // backbone hidden activation
  // One backbone for all tasks (APB). false: every task owns its f (independent TD3 learners
  // in lockstep), and f's layers run as grouped GEMMs like the adapters.
  bool shared_backbone = true;
  void Validate() const;
};

// Caller-owned workspace, sized once for the largest row count.
struct ApbPolicyCache {
  int64_t capacity = 0;
  RowMatrix g_out;   // (capacity x obs_dim)  g_k(s)
  MlpCache f;        // backbone activations; output (capacity x act_dim)
  RowMatrix action;  // (capacity x act_dim)  tanh(h_k(.)), the policy output
  RowMatrix d_pre;   // (capacity x act_dim)  gradient before tanh
  RowMatrix d_f;     // (capacity x act_dim)  gradient at f's output
  RowMatrix d_g;     // (capacity x obs_dim)  gradient at g's output
};

class ApbPolicy {
 public:
  explicit ApbPolicy(const ApbPolicyConfig& config);
  ApbPolicy(const ApbPolicy&) = delete;
  ApbPolicy& operator=(const ApbPolicy&) = delete;

  ApbPolicyCache MakeCache(int64_t max_rows) const;

  // Actions for obs (rows x obs_dim), rows = num_tasks * rows_per_task grouped by task;
  // read them with Action(cache, rows). obs must stay unchanged until Backward.
  void Forward(ConstMatrixView obs, int64_t rows_per_task, ApbPolicyCache& cache) const;
  // The same for rows [r0, r0 + n) only, all of task k, GEMMs run as `exec` says; safe for
  // disjoint rows concurrently. obs holds all rows.
  void ForwardRows(int task, ConstMatrixView obs, int64_t r0, int64_t n, ApbPolicyCache& cache,
                   Exec exec) const;
  ConstMatrixView Action(const ApbPolicyCache& cache, int64_t rows) const;  // (rows x act_dim)

  // Backward of the last Forward given d_action (rows x act_dim). Gradients accumulate into
  // every unfrozen group; the backbone's are scaled by backbone_grad_scale (1/num_tasks gives
  // the mean over tasks of their losses, apb.md §3) and, for a shared backbone over several
  // tasks, summed over tasks by the backbone reducer. A frozen backbone still passes input
  // gradients to g. d_obs (rows x obs_dim; null to skip) is overwritten.
  void Backward(ConstMatrixView obs, ConstMatrixView d_action, int64_t rows_per_task,
                float backbone_grad_scale, ApbPolicyCache& cache, MatrixView* d_obs = nullptr);

  // Sums per-task backbone gradients: parts (n x part_size, this process's tasks in order)
  // into out (part_size). The default is the one-process tree sum; a multi-process run sets
  // one that also adds the other processes' tasks (dist::Communicator::TreeSumAll).
  using BackboneReducer =
      std::function<void(std::span<const float> parts, int64_t part_size, std::span<float> out)>;
  void set_backbone_reducer(BackboneReducer reducer) { reducer_ = std::move(reducer); }

  // Inits: fan-in uniform for the backbone and for meta-training adapters; scaled normal for
  // adaptation adapters. One Rng stream per task is the caller's choice of `rng`.
  // InitBackboneFanIn initialises every task's backbone when it is not shared.
  void InitBackboneFanIn(Rng& rng);
  void InitAdaptersFanIn(int task, Rng& rng);
  void InitAdaptersScaledNormal(int task, float scale, Rng& rng);

  ParamSet& params() { return params_; }
  const ParamSet& params() const { return params_; }
  int adapter_group() const { return adapter_group_; }
  int backbone_group() const { return backbone_group_; }
  const ApbPolicyConfig& config() const { return config_; }
  StackedAffine& g() { return g_; }
  Mlp& f() { return f_; }
  StackedAffine& h() { return h_; }
  // GEMM flops of one forward over `rows` rows.
  double ForwardFlops(int64_t rows) const;

 private:
  void BackboneBackwardByTask(ConstMatrixView d_f, int64_t rows_per_task, float scale,
                              ApbPolicyCache& cache, MatrixView* d_g);

  ApbPolicyConfig config_;
  ParamSet params_;
  int adapter_group_, backbone_group_;
  StackedAffine g_;
  Mlp f_;
  StackedAffine h_;
  BackboneReducer reducer_;
  // Task k's backbone gradient sits at [begin + k * len, begin + (k + 1) * len) with begin,
  // len the backbone group's slab range: a slab-sized span starting at k * len then puts it
  // where the functional backward writes (the backbone is the slab's last group).
  std::vector<float> task_grads_;
  std::vector<float> summed_grad_;  // (len)
  std::vector<float> sum_scratch_;  // the tree sum's
};

}  // namespace apb::nn
