// A one-layer GRU over a batch of sequences, with PyTorch's nn.GRU gate equations and weight
// layout (weights load from and compare with a PyTorch model unchanged):
//   r = σ(W_ir x + b_ir + W_hr h + b_hr)
//   z = σ(W_iz x + b_iz + W_hz h + b_hz)
//   n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))
//   h' = (1 - z) ⊙ n + z ⊙ h
// weight_ih (3H x in) and weight_hh (3H x H) stack the gates in the order r, z, n.
// VariBAD's belief encoder and Meta-DT's context encoder.
//
// Sequences are time-major: row t * B + b is step t of sequence b. A `keep` mask (T*B; 1 or 0,
// any value is allowed) multiplies the state before each step, h_prev = keep ⊙ h_{t-1}, so a 0
// resets sequence b to the zero state at step t (an episode boundary) and the gradient stops
// there too. The input projections of all steps are one GEMM, the recurrent one a (B x 3H)
// GEMM per step; the weight gradients are one GEMM each over all steps after the time loop.
// Nothing is heap-allocated once the cache exists. Every step's gate arithmetic runs row by
// row in the same code, so a Step() chain gives the same bits as Forward() over the sequence,
// and both give the same bits on any thread count.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "common/rng.h"
#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::nn {

// Caller-owned workspace for sequences of up to max_steps steps of max_batch rows.
struct GruCache {
  int64_t max_steps = 0;
  int64_t max_batch = 0;
  RowMatrix gx;      // (max_steps*max_batch x 3H) W_ih x + b_ih
  RowMatrix gh;      // (max_steps*max_batch x 3H) W_hh h_prev + b_hh
  RowMatrix gates;   // (max_steps*max_batch x 3H) r, z, n after their activations
  RowMatrix h_prev;  // (max_steps*max_batch x H) the state each step read (keep applied)
  RowMatrix h;       // (max_steps*max_batch x H) the state each step wrote: the output
  RowMatrix d_gx;    // (max_steps*max_batch x 3H) gradient of the input-side pre-activations
  RowMatrix d_gh;    // (max_steps*max_batch x 3H) gradient of W_hh h_prev + b_hh
  RowMatrix d_h;     // (max_batch x H) gradient of the state between steps
};

class Gru {
 public:
  // Registers "<name>.weight_ih" (3H x in), "<name>.weight_hh" (3H x H), "<name>.bias_ih" (3H)
  // and "<name>.bias_hh" (3H) in `group` of `params` (not allocated yet).
  Gru(ParamSet& params, const std::string& name, int64_t in_dim, int64_t hidden_dim, int group);
  Gru(const Gru&) = delete;
  Gru& operator=(const Gru&) = delete;

  GruCache MakeCache(int64_t max_steps, int64_t max_batch) const;

  // Runs `steps` steps over x (steps*B x in) from h0 (B x H); B = h0.rows. keep is empty (no
  // resets) or (steps*B). The outputs are Output(cache, steps * B). x and keep must stay
  // unchanged until the matching Backward.
  void Forward(ConstMatrixView x, int64_t steps, ConstMatrixView h0, std::span<const float> keep,
               GruCache& cache) const;
  // (rows x H) view of the last Forward's hidden states, rows = steps * B.
  ConstMatrixView Output(const GruCache& cache, int64_t rows) const;

  // Backward of the last Forward given d_out (steps*B x H), the loss gradient w.r.t. every
  // output state. truncate > 0 cuts the gradient through the state between steps kL - 1 and
  // kL for every k ≥ 1 (PyTorch's detach every L steps: truncated BPTT); 0 is the full BPTT.
  // d_x (steps*B x in) and d_h0 (B x H) are OVERWRITTEN (null skips); weight gradients
  // accumulate, scaled by `scale`, unless param_grads is false or the group is frozen.
  void Backward(ConstMatrixView x, int64_t steps, ConstMatrixView d_out,
                std::span<const float> keep, int64_t truncate, GruCache& cache, float scale,
                bool param_grads, MatrixView* d_x, MatrixView* d_h0);

  // One step for acting: h (B x H) := GRU(x (B x in), keep ⊙ h), keep empty or (B). Uses the
  // cache's first step; the same bits as the matching step of Forward.
  void Step(ConstMatrixView x, std::span<const float> keep, MatrixView h, GruCache& cache) const;

  // PyTorch's default: every weight and bias ~ U(-1/sqrt(H), 1/sqrt(H)).
  void InitPyTorchDefault(Rng& rng);
  // VariBAD's encoder (models/encoder.py): orthogonal weights (PyTorch's orthogonal_, each
  // whole (3H x cols) matrix), zero biases.
  void InitOrthogonal(Rng& rng);

  int64_t in_dim() const { return in_dim_; }
  int64_t hidden_dim() const { return hidden_; }
  int group() const { return group_; }
  ParamSet& params() { return *params_; }
  const ParamSet& params() const { return *params_; }
  float* WeightIh() { return params_->Value(w_ih_); }
  float* WeightHh() { return params_->Value(w_hh_); }
  float* BiasIh() { return params_->Value(b_ih_); }
  float* BiasHh() { return params_->Value(b_hh_); }
  // GEMM flops of one step's forward over `batch` rows (backward with weight gradients: twice).
  double StepFlops(int64_t batch) const { return 2.0 * batch * 3 * hidden_ * (in_dim_ + hidden_); }

 private:
  void CheckCache(const GruCache& cache, int64_t steps, int64_t batch) const;
  // Step t of the recurrence over rows [t*B, (t+1)*B) of the cache, given its h_prev rows.
  void StepRows(int64_t row0, int64_t batch, GruCache& cache) const;

  ParamSet* params_;
  int64_t in_dim_, hidden_;
  int group_;
  int w_ih_, w_hh_, b_ih_, b_hh_;
};

// w (rows x cols) := gain * a (semi-)orthogonal matrix, PyTorch's nn.init.orthogonal_: QR of a
// standard-normal matrix, signs fixed by diag(R), transposed when rows < cols.
void InitOrthogonalMatrix(int64_t rows, int64_t cols, float gain, Rng& rng, float* w);

}  // namespace apb::nn
