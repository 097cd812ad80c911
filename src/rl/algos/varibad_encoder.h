// VariBAD's belief encoder (baselines.md §6.1; the reference's models/encoder.py): at step t
// the GRU reads [emb_a(a_t), emb_s(s_{t+1}), emb_r(r_t)], each embedding Linear + ReLU, and two
// linear heads turn its state into the belief q_t = N(μ_t, diag(exp(log σ²_t))). The prior is
// the heads at the zero state. Sequences are time-major (row t * B + b); the belief rows of a
// sequence forward are (steps + 1) * B: rows [0, B) the prior, rows [(t + 1) B, (t + 2) B) after
// step t. Each belief row is [μ | log σ²] (2 latent columns).
#pragma once

#include <cstdint>

#include "common/config_fields.h"
#include "common/rng.h"
#include "nn/gru.h"
#include "nn/mlp.h"
#include "nn/params.h"

namespace apb::rl {

struct VaribadEncoderConfig {
  int64_t action_embed = 16;
  int64_t state_embed = 32;
  int64_t reward_embed = 16;
  int64_t hidden = 128;  // GRU width
  int64_t latent = 5;
};

template <class V>
void VisitFields(VaribadEncoderConfig& c, V& v) {
  v.Field("action_embed", c.action_embed, {.lo = 1, .hi = 4096});
  v.Field("state_embed", c.state_embed, {.lo = 1, .hi = 4096});
  v.Field("reward_embed", c.reward_embed, {.lo = 1, .hi = 4096});
  v.Field("hidden", c.hidden, {.lo = 1, .hi = 4096});
  v.Field("latent", c.latent, {.lo = 1, .hi = 4096});
}

// Caller-owned workspace for up to max_steps steps of max_batch sequences.
struct VaribadEncoderCache {
  nn::MlpCache emb_a, emb_s, emb_r;  // (steps*B x embed) each
  nn::GruCache gru;
  nn::MlpCache heads;                // ((steps+1)*B x 2 latent)
  nn::RowMatrix emb;                 // (steps*B x embed total) the GRU input
  nn::RowMatrix states;              // ((steps+1)*B x hidden): zero rows, then the GRU outputs
  nn::RowMatrix d_states;            // ((steps+1)*B x hidden)
  nn::RowMatrix d_emb;               // (steps*B x embed total)
  nn::RowMatrix d_part;              // (steps*B x max embed) one embedding's output gradient
};

class VaribadEncoder {
 public:
  // Registers "<name>.emb_a/emb_s/emb_r/gru/heads" in `group` of `params` (not allocated).
  VaribadEncoder(nn::ParamSet& params, const std::string& name, const VaribadEncoderConfig& config,
                 int obs_dim, int act_dim, int group);

  // Embeddings and heads PyTorch's nn.Linear default; the GRU orthogonal with zero biases.
  void Init(Rng& rng);
  VaribadEncoderCache MakeCache(int64_t max_steps, int64_t max_batch) const;

  // Beliefs over `steps` steps of B sequences from the zero state: action (steps*B x act),
  // reward (steps*B x 1), next_obs (steps*B x obs). The result is Beliefs(cache, steps, B).
  void Forward(nn::ConstMatrixView action, nn::ConstMatrixView reward,
               nn::ConstMatrixView next_obs, int64_t steps, VaribadEncoderCache& cache) const;
  nn::ConstMatrixView Beliefs(const VaribadEncoderCache& cache, int64_t steps, int64_t batch) const;
  // Backward of the last Forward given d_beliefs ((steps+1)*B x 2 latent); weight gradients
  // accumulate (the inputs are data: no input gradients). truncate: nn::Gru::Backward's.
  void Backward(nn::ConstMatrixView action, nn::ConstMatrixView reward,
                nn::ConstMatrixView next_obs, int64_t steps, nn::ConstMatrixView d_beliefs,
                int64_t truncate, VaribadEncoderCache& cache);

  // Acting: reads one transition per row (B rows), updating hidden (B x H) in place and
  // writing belief (B x 2 latent). Bit-identical to the matching rows of Forward.
  void Step(nn::ConstMatrixView action, nn::ConstMatrixView reward, nn::ConstMatrixView next_obs,
            nn::MatrixView hidden, nn::MatrixView belief, VaribadEncoderCache& cache) const;
  // The prior belief (the heads at the zero state) into every row of belief (B x 2 latent).
  void Prior(nn::MatrixView belief) const;

  const VaribadEncoderConfig& config() const { return config_; }
  int64_t latent() const { return config_.latent; }
  int64_t hidden() const { return config_.hidden; }

 private:
  void Embed(nn::ConstMatrixView action, nn::ConstMatrixView reward, nn::ConstMatrixView next_obs,
             int64_t rows, VaribadEncoderCache& cache) const;

  VaribadEncoderConfig config_;
  int64_t embed_total_;
  nn::Mlp emb_a_, emb_s_, emb_r_;
  nn::Gru gru_;
  nn::Mlp heads_;
};

}  // namespace apb::rl
