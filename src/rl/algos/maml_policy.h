// The policy of the gradient-based meta-learners (MAML, ANIL, CAVIA; baselines.md §2-4) and
// its maths at any flat parameter vector x laid out like params()'s slab: a diagonal Gaussian
// whose mean is an MLP of [s, φ] (φ: CAVIA's context, absent when context_dim == 0) and whose
// log-std is one state-independent vector.
//
// Second order. The meta-gradient through the inner step θ' = θ - α M ∇L_in(θ) and the TRPO
// Fisher product through it need Hessian-vector products of the inner loss. They are exact:
// Pearlmutter's R-op (forward-over-reverse), not central differences of gradients. Why: the
// networks are float32, and a central difference in float32 loses about half the digits
// (truncation error ~ε², rounding ~1e-7/ε), which conjugate gradient then amplifies; the R-op
// costs about two gradient passes (the same as a central difference) and is exact up to
// float rounding. The HVP test checks it against the exact Hessian of a tiny network computed
// with hyper-dual numbers in double.
//
// Every function works on one task's rows with serial kernels, so callers run tasks in
// parallel (one workspace per thread) and the bits never depend on the thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "common/rng.h"
#include "nn/activation.h"
#include "nn/log_std_param.h"
#include "nn/mlp.h"
#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::rl {

struct MamlPolicyShape {
  int obs_dim = 0, act_dim = 0;
  int context_dim = 0;  // CAVIA's φ, concatenated to the input
  std::vector<int64_t> hidden = {64, 64};
  nn::Activation activation = nn::Activation::kTanh;  // hidden layers; the mean is linear
};

// The parts of the slab a mask can select.
enum class PolicyPart { kBody, kHead, kLogStd, kContext };

// One task's rows for a policy-gradient term: loss = -Σ_r weight_r log π_x(action_r | obs_r).
struct PgBatch {
  nn::ConstMatrixView obs;        // (n x obs_dim)
  nn::ConstMatrixView action;     // (n x act_dim)
  std::span<const float> weight;  // (n)
};

// The blocks of the slab where a vector has a nonzero entry: each mean layer's weight and bias
// together (bit l), and φ. The log-std is left out: its products are cheap and always done.
struct SlabBlocks {
  uint64_t layers = 0;
  bool context = false;
  bool Layer(int l) const { return (layers >> l) & 1u; }
  bool Covers(const SlabBlocks& o) const {
    return (o.layers & ~layers) == 0 && (!o.context || context);
  }
};

// What the products at one x on one set of rows share: the input [s, φ], the layers' outputs
// and, for Hessian-vector products, the plain backward of the policy-gradient loss. Prepared
// once, a point serves every product there: TRPO's conjugate-gradient iterations repeat them
// per task at the same θ and θ'_k.
struct MamlPolicyPoint {
  nn::RowMatrix in;                  // (n x in_dim) [s, φ]
  std::vector<nn::RowMatrix> h;      // (n x dims[l+1]) layer outputs; h.back() is the mean
  std::vector<nn::RowMatrix> dh;     // dloss/dh of the policy-gradient loss (PG points)
  SlabBlocks dh_serves;              // the blocks whose Hessian-vector products dh serves
};

// Scratch of one thread; buffers are sized on the first call for a row count (no allocation
// while the row count stays the same).
struct MamlPolicyWorkspace {
  MamlPolicyPoint point;              // the point of the last call that prepared none
  nn::RowMatrix r_in;                 // (n x in_dim) the input's R-direction [0, v_φ]
  std::vector<nn::RowMatrix> rh, rdh; // (n x dims[l+1]) R of the layers' outputs and of dh
  std::vector<nn::RowMatrix> dh;      // (n x dims[l+1]) dloss/dh along v (the Fisher product)
  nn::RowMatrix delta, rdelta;        // (n x widest) dloss/dz of the current layer and R-op
  nn::RowMatrix dx, rdx;              // (n x widest) dloss/d(input) of the first layer
  uint64_t rh_live = 0;               // bit l: rh[l] may be nonzero (else it is all zero)
  bool r_in_live = false;             // r_in may be nonzero
  // R of layer l's output (l = -1: of the input) may be nonzero
  bool RLive(int l) const { return l < 0 ? r_in_live : (rh_live >> l) & 1u; }
};

class MamlPolicy {
 public:
  explicit MamlPolicy(const MamlPolicyShape& shape);
  MamlPolicy(const MamlPolicy&) = delete;
  MamlPolicy& operator=(const MamlPolicy&) = delete;

  // Xavier-uniform weights, zero biases (pytorch-maml-rl), log-std log(init_std), φ = 0.
  void Init(Rng& rng, float init_std);

  nn::ParamSet& params() { return params_; }
  const nn::ParamSet& params() const { return params_; }
  int64_t size() const { return params_.size(); }
  const MamlPolicyShape& shape() const { return shape_; }
  // 1 on the slab entries of the given parts, 0 elsewhere (padding included).
  std::vector<float> Mask(std::initializer_list<PolicyPart> parts) const;

  // The mean (n x act_dim) at x, left in ws (Mean(ws)) for the backward passes.
  void Forward(std::span<const float> x, nn::ConstMatrixView obs, MamlPolicyWorkspace& ws) const;
  nn::ConstMatrixView Mean(const MamlPolicyWorkspace& ws) const;
  // (1 x act_dim) inside x.
  nn::ConstMatrixView LogStd(std::span<const float> x) const;
  // log π_x(action | obs), (n).
  void LogProb(std::span<const float> x, nn::ConstMatrixView obs, nn::ConstMatrixView action,
               MamlPolicyWorkspace& ws, std::span<float> log_prob) const;

  // grad (P) = ∇_x loss of the batch (overwritten); returns the loss. With `wanted` (P, e.g.
  // the inner step's mask), grad is computed only on the blocks where wanted has a nonzero
  // entry and the log-std, and is 0 elsewhere: ANIL's head needs no backward pass through the
  // body, CAVIA's φ no weight gradients. The entries computed are the bits of the full call.
  double PgGradient(std::span<const float> x, const PgBatch& b, MamlPolicyWorkspace& ws,
                    std::span<float> grad, std::span<const float> wanted = {}) const;
  // hv (P) = ∇²_x loss · v, exact (R-op); overwritten. `wanted` as for PgGradient. The
  // products of v's all-zero blocks are skipped (v = M u for the inner step's mask M).
  void PgHessianVector(std::span<const float> x, const PgBatch& b, std::span<const float> v,
                       MamlPolicyWorkspace& ws, std::span<float> hv,
                       std::span<const float> wanted = {}) const;
  // fv (P) = F v, F the Hessian in y at y = x of mean_r KL(π_x(s_r) ‖ π_y(s_r)) over obs:
  // Jᵀ Σ⁻¹ J / n on the mean's parameters (and φ), 2 I on the log-std; overwritten.
  void FisherVector(std::span<const float> x, nn::ConstMatrixView obs, std::span<const float> v,
                    MamlPolicyWorkspace& ws, std::span<float> fv) const;

  // The same products at a prepared point (the same bits): x and the rows must be those the
  // point was prepared with. A PG point serves Hessian-vector products of every block.
  void PreparePgPoint(std::span<const float> x, const PgBatch& b, MamlPolicyWorkspace& ws,
                      MamlPolicyPoint& point) const;
  void PrepareFisherPoint(std::span<const float> x, nn::ConstMatrixView obs,
                          MamlPolicyPoint& point) const;
  void PgHessianVector(const MamlPolicyPoint& point, std::span<const float> x, const PgBatch& b,
                       std::span<const float> v, MamlPolicyWorkspace& ws, std::span<float> hv,
                       std::span<const float> wanted = {}) const;
  void FisherVector(const MamlPolicyPoint& point, std::span<const float> x,
                    std::span<const float> v, MamlPolicyWorkspace& ws,
                    std::span<float> fv) const;

 private:
  void FitPoint(int64_t n, bool with_dh, MamlPolicyPoint& p) const;
  void FitScratch(int64_t n, MamlPolicyWorkspace& ws) const;
  // The input and the layers' outputs at x into p.
  void ForwardInto(std::span<const float> x, nn::ConstMatrixView obs, bool with_dh,
                   MamlPolicyPoint& p) const;
  // The policy-gradient loss's forward and plain backward at x into p, for the products of
  // `serves`' blocks; grad (if non-empty, overwritten): the gradient on them and the log-std.
  // Returns the loss.
  double PgPass(std::span<const float> x, const PgBatch& b, const SlabBlocks& serves,
                MamlPolicyWorkspace& ws, MamlPolicyPoint& p, std::span<float> grad) const;
  // Every block, or those where v is nonzero (v empty: every block).
  SlabBlocks NonzeroBlocks(std::span<const float> v) const;
  // The plain backward from dh.back(): dh's lower layers, and grad (if non-empty) on the wanted
  // blocks; it stops below the lowest wanted block.
  void PlainBackward(std::span<const float> x, const MamlPolicyPoint& p,
                     std::vector<nn::RowMatrix>& dh, const SlabBlocks& wanted,
                     MamlPolicyWorkspace& ws, std::span<float> grad) const;
  // R-forward along v at p: rh[l] = J_l v; skips the products of v's zero blocks.
  void ForwardR(const MamlPolicyPoint& p, std::span<const float> x, std::span<const float> v,
                const SlabBlocks& v_blocks, MamlPolicyWorkspace& ws) const;
  // The R-op of the plain backward at a PG point, from rdh.back(), into hv's wanted blocks.
  void BackwardR(const MamlPolicyPoint& p, std::span<const float> x, std::span<const float> v,
                 const SlabBlocks& v_blocks, const SlabBlocks& wanted, MamlPolicyWorkspace& ws,
                 std::span<float> hv) const;
  void CheckSizes(std::span<const float> x, std::span<const float> v, std::span<const float> out,
                  const char* what) const;
  const float* W(std::span<const float> x, int l) const { return x.data() + weight_off_[l]; }
  const float* B(std::span<const float> x, int l) const { return x.data() + bias_off_[l]; }

  MamlPolicyShape shape_;
  std::vector<int64_t> dims_;  // in_dim, hidden..., act_dim
  nn::ParamSet params_;
  std::unique_ptr<nn::Mlp> mean_;  // registers the layers; maths here reads its offsets
  std::unique_ptr<nn::LogStdParam> log_std_;
  int context_tensor_ = -1;
  std::vector<int64_t> weight_off_, bias_off_;
  int64_t log_std_off_ = 0, context_off_ = 0;
};

}  // namespace apb::rl
