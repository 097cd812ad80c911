// VariBAD's VAE (baselines.md §6.1; the reference's vae.py): the belief encoder
// (rl/algos/varibad_encoder.h) and a decoder of rewards, or of next states (walker), trained
// on whole BAMDP trajectories. Per trajectory b, at E ELBO indices t (beliefs q_0 = prior ...
// q_T) a latent z ~ q_t is drawn by reparameterisation and decoded at D steps j of the whole
// trajectory, past and future:
//   loss = 1/B Σ_b [ Σ_e Σ_d mean_k (dec(z_be, inputs_j)_k - target_j,k)^2
//                    + kl_weight Σ_e KL(q_{t_be} ‖ q_{t_be - 1}) ],   q_{-1} = N(0, I)
// (sums over ELBO terms and decodes, mean over trajectories: vae_avg_elbo_terms and
// vae_avg_reconstruction_terms off, as in every reference configuration). The reward decoder
// reads [z, s_{j+1}, s_j, a_j]; the state decoder [z, s_j, a_j] and predicts s_{j+1}.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/config_fields.h"
#include "nn/adam.h"
#include "nn/mlp.h"
#include "rl/algos/varibad_buffer.h"
#include "rl/algos/varibad_decoder.h"
#include "rl/algos/varibad_encoder.h"

namespace apb::rl {

struct VaribadVaeConfig {
  VaribadEncoderConfig encoder;
  std::vector<int64_t> decoder_hidden = {64, 32};  // ReLU
  bool decode_state = false;                       // next states instead of rewards
  double kl_weight = 0.1;
  float learning_rate = 1e-3f;
  float max_grad_norm = 1.0f;
  int batch = 10;             // trajectories per update
  int elbo_samples = 50;      // ELBO indices per trajectory; 0: every t in [0, T]
  int decode_samples = 50;    // decoded steps per ELBO term; 0: every j in [0, T)
  int64_t tbptt = 50;         // GRU truncation; 0: full BPTT
};

template <class V>
void VisitFields(VaribadVaeConfig& c, V& v) {
  v.Field("decoder_hidden", c.decoder_hidden, {.lo = 1, .hi = 4096, .min_size = 0, .max_size = 16});
  v.Field("decode_state", c.decode_state, {});
  v.Field("kl_weight", c.kl_weight, {.lo = 0, .hi = 1e6});
  v.Field("learning_rate", c.learning_rate, {.lo = 0, .hi = 100, .lo_open = true});
  v.Field("max_grad_norm", c.max_grad_norm, {.lo = 0, .hi = 1e6, .lo_open = true});
  v.Field("batch", c.batch, {.lo = 1, .hi = 1 << 20});
  v.Field("elbo_samples", c.elbo_samples, {.lo = 0, .hi = 1 << 20});
  v.Field("decode_samples", c.decode_samples, {.lo = 0, .hi = 1 << 20});
  v.Field("tbptt", c.tbptt, {.lo = 0, .hi = 1e9});
  v.Section("encoder", c.encoder);
}

// The random choices of one VAE loss: ELBO indices, decode steps and the latent noise.
struct VaeSample {
  int64_t elbos = 0, decodes = 0;  // E and D per trajectory
  std::vector<int64_t> elbo_t;     // (B x E), t in [0, T]
  std::vector<int64_t> decode_j;   // (B x E x D), j in [0, T)
  nn::RowMatrix eps;               // (B*E x latent)
};

struct VaeLoss {
  double reconstruction = 0.0, kl = 0.0, total = 0.0;
};

class VaribadVae {
 public:
  VaribadVae(const VaribadVaeConfig& config, int obs_dim, int act_dim, uint64_t seed);

  // Draws E, D indices and the noise for B trajectories of T steps.
  VaeSample DrawSample(int64_t steps, int64_t batch, Rng& rng) const;
  // The loss of `batch` at `sample`; its gradients are written into params() (zeroed first).
  VaeLoss LossAndGradients(const TrajectoryBatch& batch, const VaeSample& sample);
  // One update: sample config.batch trajectories, the loss, grad-norm clipping, Adam.
  VaeLoss Update(const VaribadBuffer& buffer, Rng& rng);

  VaribadEncoder& encoder() { return encoder_; }
  const VaribadEncoder& encoder() const { return encoder_; }
  nn::ParamSet& params() { return params_; }
  nn::Adam& adam() { return *adam_; }
  const nn::Mlp& decoder() const { return decoder_->mlp(); }
  const VaribadVaeConfig& config() const { return config_; }

 private:
  void Decode(const TrajectoryBatch& batch, const VaeSample& sample, VaeLoss& loss);
  void Kl(int64_t steps, int64_t batch, const VaeSample& sample, VaeLoss& loss);

  VaribadVaeConfig config_;
  int obs_dim_, act_dim_;
  nn::ParamSet params_;
  VaribadEncoder encoder_;
  std::unique_ptr<PairDecoder> decoder_;
  std::unique_ptr<nn::Adam> adam_;
  // workspace, grown to the largest batch seen
  VaribadEncoderCache enc_cache_;
  TrajectoryBatch batch_;
  nn::RowMatrix mean_, log_std_, d_mean_, d_log_std_, d_beliefs_;  // ((T+1)*B x .)
  nn::RowMatrix kl_, d_kl_, d_q_mean_, d_q_log_std_;               // (T*B x .)
  nn::RowMatrix z_mean_, z_log_std_, z_, d_z_, d_z_mean_, d_z_log_std_;  // (B*E x latent)
  nn::RowMatrix dec_x_;                // (T*B x decoder inputs but z): every step's
  std::vector<int64_t> dec_step_;       // (B*E*D): the step row of each decoded pair
  nn::RowMatrix d_pred_;                // (B*E*D x .)
};

}  // namespace apb::rl
