// Meta-DT's decision transformer (Wang et al. 2024, NJU-RL/Meta-DT meta_dt/model.py), stage 2
// of baselines.md §7.1: a trajectory of K steps becomes the 3K tokens (R̂_1, s_1, a_1, R̂_2, ...):
//  - returns-to-go and actions through their own Linear layers;
//  - the state token Linear([Linear(s -> context_dim) | z] -> dim), z the frozen world model's
//    task context;
//  - a learned timestep embedding added to all three tokens of a step (no positional
//    embedding), then the embedding LayerNorm;
//  - optionally a prompt of k steps, embedded by separate Linear layers and timestep table (no
//    z, no LayerNorm, as in the reference), prepended to every sequence;
//  - embedding dropout, the GPT-2 stack of nn/transformer.h, and the action predicted from each
//    step's state token through Linear + tanh.
// Sequences are left-padded: mask[b * steps + t] is 0 for padding, and padded steps neither
// are attended to nor count in the loss. The loss is the MSE over valid steps and action
// dimensions (meta_dt/trainer.py).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include "common/rng.h"
#include "nn/embedding.h"
#include "nn/layer_norm.h"
#include "nn/params.h"
#include "nn/stacked_affine.h"
#include "nn/transformer.h"

namespace apb::nn {

struct DecisionTransformerConfig {
  int64_t state_dim = 0;
  int64_t act_dim = 0;
  int64_t context_dim = 16;   // z, and the state encoder's output width
  int64_t horizon = 20;       // K steps per sequence (Meta-DT cheetah-vel: 20)
  int64_t prompt_length = 5;  // k prompt steps; 0 builds no prompt layers
  int64_t max_timestep = 1000;  // timestep table rows: timesteps lie in [0, max_timestep)
  TransformerConfig transformer;
  void Validate() const;  // apb::Error naming the field
};

// One batch of `batch` sequences of `steps` <= horizon steps, row b * steps + t for step t of
// sequence b (steps left-padded). Prompts use the same layout with steps <= prompt_length and
// no contexts.
struct DtSegment {
  int64_t batch = 0;
  int64_t steps = 0;
  ConstMatrixView returns_to_go;       // (batch * steps x 1)
  ConstMatrixView states;              // (batch * steps x state_dim)
  ConstMatrixView contexts;            // (batch * steps x context_dim); unused in prompts
  ConstMatrixView actions;             // (batch * steps x act_dim)
  std::span<const int32_t> timesteps;  // (batch * steps)
  std::span<const uint8_t> mask;       // (batch * steps) 1 real, 0 padding
};

// Caller-owned activations, sized for max_batch sequences with a prompt.
struct DtCache {
  int64_t max_batch = 0;
  int64_t batch = 0, steps = 0, prompt_steps = 0;  // of the last Forward
  bool training = false;
  uint64_t seed = 0;
  RowMatrix s_enc, cat;            // (B K x context_dim), (B K x 2 context_dim)
  RowMatrix e_r, e_s, e_a;         // (B K x dim) per-kind embeddings, time added
  RowMatrix tokens, tokens_ln;     // (3 B K x dim) interleaved, before / after embed_ln
  LayerNormCache ln_stats;
  RowMatrix p_r, p_s, p_a;         // (B k x dim) prompt embeddings, time added
  RowMatrix seq, keep;             // (B T x dim), T = 3 (k + K): model input and its dropout
  std::vector<uint8_t> seq_mask;   // (B T)
  TransformerCache transformer;
  RowMatrix state_h;               // (B K x dim) final state tokens
  RowMatrix pred, d_pred;          // (B K x act_dim) tanh actions, loss gradient
  RowMatrix d_seq, d_out;          // (B T x dim)
  RowMatrix d_tokens;              // (3 B K x dim)
  RowMatrix d_cat;                 // (B K x 2 context_dim)
};

class DecisionTransformer {
 public:
  // Registers every tensor under "<name>." in `group` of `params`.
  DecisionTransformer(ParamSet& params, const std::string& name,
                      const DecisionTransformerConfig& config, int group);

  DtCache MakeCache(int64_t max_batch) const;
  // torch defaults for the embeddings and the head (Linear: U(+-1/sqrt(in)); timestep tables
  // N(0, 1); LayerNorm 1 / 0), GPT-2's initialisation for the transformer.
  void Init(Rng& rng);

  // Predicted actions Actions(cache) (batch * steps x act_dim) for `seg`, with `prompt`
  // (batch sequences, or null for none). `training` switches dropout on, its masks fixed by
  // `seed`. The inputs must stay unchanged until Backward.
  void Forward(const DtSegment& seg, const DtSegment* prompt, bool training, uint64_t seed,
               DtCache& cache) const;
  ConstMatrixView Actions(const DtCache& cache) const;
  // Mean squared error of the last Forward's actions against `target` (batch * steps x act_dim)
  // over valid steps; writes its gradient into cache.d_pred. apb::Error if no step is valid.
  double ActionLoss(const DtSegment& seg, ConstMatrixView target, DtCache& cache) const;
  // Gradients of that loss ACCUMULATE into the ParamSet's gradients. Once per Forward: it
  // reuses the cache's embedding buffers for their gradients.
  void Backward(const DtSegment& seg, const DtSegment* prompt, DtCache& cache);

  const DecisionTransformerConfig& config() const { return config_; }
  Transformer& transformer() { return transformer_; }

 private:
  void CheckSegment(const char* what, const DtSegment& seg, int64_t max_steps, int64_t batch,
                    bool contexts) const;
  void EmbedMain(const DtSegment& seg, DtCache& cache) const;
  void EmbedPrompt(const DtSegment& prompt, DtCache& cache) const;
  void AssembleSequence(const DtSegment& seg, const DtSegment* prompt, DtCache& cache) const;
  void BackwardMain(const DtSegment& seg, DtCache& cache);
  void BackwardPrompt(const DtSegment& prompt, DtCache& cache);

  // The prompt's own embeddings (model.py's prompt_embed_*).
  struct PromptLayers {
    StackedAffine embed_return, embed_action, embed_state;
    Embedding embed_timestep;
  };

  DecisionTransformerConfig config_;
  StackedAffine embed_return_, embed_action_, state_encoder_, embed_state_;
  Embedding embed_timestep_;
  LayerNorm embed_ln_;
  std::optional<PromptLayers> prompt_;  // none when prompt_length == 0
  Transformer transformer_;
  StackedAffine predict_action_;
};

}  // namespace apb::nn
