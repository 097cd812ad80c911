// Meta-DT's world model, stage 1 of baselines.md §7.1 (the reference's context/model.py and
// train_context.py):
//  - the context encoder reads the h transitions before t (rl/dt_segments.h's windows): each
//    of s, a, r through Linear + ReLU to `embed` columns, [s | a | r] into a GRU of `hidden`,
//    and z = Linear(hidden -> context_dim) of the last step's state; deterministic (no KL);
//  - the reward decoder (s, a, s', z) -> hidden -> hidden -> r (cheetah, ant), or the state
//    decoder (s, a, z) -> hidden -> hidden -> s' (hopper, walker), ReLU between layers;
//  - the loss is the MSE of the decoder's prediction (the mean over rows and outputs), its
//    gradient flowing through z into the encoder; Adam and global grad-norm clipping (1.0).
// After stage 1 the encoder gives every dataset transition its z (frozen) for stage 2.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "common/config_fields.h"
#include "common/rng.h"
#include "nn/adam.h"
#include "nn/gru.h"
#include "nn/mlp.h"
#include "nn/params.h"
#include "rl/dt_segments.h"

namespace apb::rl {

struct MetaDtWorldModelConfig {
  int64_t embed = 16;           // per-input embedding width
  int64_t hidden = 128;         // GRU and decoder width (context_hidden_dim)
  int64_t context_dim = 16;     // z
  int64_t context_horizon = 4;  // h
  bool decode_state = false;    // state decoder (hopper, walker) instead of the reward one
  int64_t batch = 128;
  double learning_rate = 1e-3;
  double grad_clip = 1.0;
};

template <class V>
void VisitFields(MetaDtWorldModelConfig& c, V& v) {
  v.Field("embed", c.embed, {.lo = 1, .hi = 4096});
  v.Field("hidden", c.hidden, {.lo = 1, .hi = 4096});
  v.Field("context_dim", c.context_dim, {.lo = 1, .hi = 4096});
  v.Field("context_horizon", c.context_horizon, {.lo = 1, .hi = 1000});
  v.Field("decode_state", c.decode_state, {});
  v.Field("batch", c.batch, {.lo = 1, .hi = 1 << 20});
  v.Field("lr", c.learning_rate, {.lo = 0, .hi = 100});
  v.Field("grad_clip", c.grad_clip, {.lo = 1e-12, .hi = 1e12});
}

// Caller-owned activations for up to max_batch transitions.
struct WorldModelCache {
  int64_t max_batch = 0, batch = 0;
  nn::MlpCache emb_s, emb_a, emb_r;  // (h B x embed) each
  nn::RowMatrix emb;                 // (h B x 3 embed) the GRU input
  nn::GruCache gru;
  nn::RowMatrix h0;                  // (B x hidden) zeros
  nn::MlpCache head;                 // (B x context_dim) z
  nn::RowMatrix dec_in;              // (B x decoder input)
  nn::MlpCache decoder;              // (B x out)
  nn::RowMatrix d_pred, d_dec_in;    // (B x out), (B x decoder input)
  nn::RowMatrix d_z, d_last;         // (B x context_dim), (B x hidden)
  nn::RowMatrix d_h;                 // (h B x hidden) gradient at every GRU output
  nn::RowMatrix d_emb, d_part;       // (h B x 3 embed), (h B x embed)
};

class MetaDtWorldModel {
 public:
  // Registers "<name>.emb_s/emb_a/emb_r/gru/head/decoder" in `group` (not allocated).
  MetaDtWorldModel(nn::ParamSet& params, const std::string& name,
                   const MetaDtWorldModelConfig& config, int64_t state_dim, int64_t act_dim,
                   int group);

  // PyTorch's defaults: Linear U(±1/sqrt(in)), GRU U(±1/sqrt(hidden)).
  void Init(Rng& rng);
  WorldModelCache MakeCache(int64_t max_batch) const;

  // z (B x context_dim) of B transitions from their windows (h B rows each).
  void Encode(const ContextWindows& w, int64_t batch, WorldModelCache& cache) const;
  nn::ConstMatrixView Z(const WorldModelCache& cache) const;
  // Encode, then the decoder's prediction (B x out) for s (B x ds), a (B x da), s' (B x ds).
  void Forward(const ContextWindows& w, nn::ConstMatrixView s, nn::ConstMatrixView a,
               nn::ConstMatrixView s_next, WorldModelCache& cache) const;
  nn::ConstMatrixView Prediction(const WorldModelCache& cache) const;
  // The MSE against target (B x out) (r: B x 1, or s': B x ds); writes its gradient.
  double Loss(nn::ConstMatrixView target, WorldModelCache& cache) const;
  // Gradients of that loss ACCUMULATE into the ParamSet's gradients.
  void Backward(const ContextWindows& w, nn::ConstMatrixView s, nn::ConstMatrixView a,
                nn::ConstMatrixView s_next, WorldModelCache& cache);

  const MetaDtWorldModelConfig& config() const { return config_; }
  int64_t out_dim() const { return decoder_.out_dim(); }
  int group() const { return group_; }

 private:
  MetaDtWorldModelConfig config_;
  int64_t state_dim_, act_dim_;
  int group_;
  nn::Mlp emb_s_, emb_a_, emb_r_;
  nn::Gru gru_;
  nn::Mlp head_, decoder_;
};

// One world-model minibatch: `batch` transitions drawn uniformly over all tasks' transitions,
// with their windows and the decoder's inputs and target.
struct WorldModelBatch {
  ContextWindows windows;
  nn::RowMatrix s, a, s_next, target;  // (B x ds), (B x da), (B x ds), (B x out)
};
void SampleWorldModelBatch(const DtSegmentSampler& data, int64_t batch, bool decode_state,
                           Rng& rng, WorldModelBatch* out);
// The rows of one task (any rows) as a batch (no sampling).
void TaskWorldModelBatch(const DtSegmentSampler& data, int task, std::span<const int64_t> rows,
                         bool decode_state, WorldModelBatch* out);

// Forward, loss, backward, clipping and an Adam step on the model's group; returns the loss.
double WorldModelStep(MetaDtWorldModel& model, nn::ParamSet& params, const WorldModelBatch& b,
                      nn::Adam& adam, WorldModelCache& cache);

// z of every transition of every task and the decoder's absolute error (summed over outputs),
// in chunks of cache.max_batch rows: SetContexts and SetPromptErrors of `data`.
void AttachContexts(const MetaDtWorldModel& model, WorldModelCache& cache, DtSegmentSampler& data);

}  // namespace apb::rl
