// VariBAD's decoder over (latent, step) pairs (rl/algos/varibad_vae.h): pair i decodes latent
// z_{i / per_latent} with the inputs x_{step[i]} of one trajectory step, through an Mlp whose
// first layer reads [z, x]. That layer splits, W [z, x] + b = Wz z + (Wx x + b): Wz z is
// computed once per latent and Wx x + b once per step, and each pair adds its two rows. The
// pairs' concatenated inputs are never built. Decoding every step at every ELBO term (the
// ant-goal configuration: 10 trajectories x 401 latents x 400 steps) makes the first layer most
// of the decoder's work and memory; after the split it is an addition per pair.
// Deterministic: every sum has a fixed order, whatever the thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "nn/mlp.h"
#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::rl {

class PairDecoder {
 public:
  // Registers the Mlp "<name>.<l>.weight/bias" (dims {latent + x_dim, hidden..., out}, ReLU
  // hidden, linear output) in `group` of `params`.
  PairDecoder(nn::ParamSet& params, const std::string& name, int64_t latent, int64_t x_dim,
              const std::vector<int64_t>& hidden, int64_t out, int group);

  // The outputs (pairs x out) of pairs = z.rows * per_latent pairs; pair i reads z row
  // i / per_latent and x row step[i]. z, x and step must stay unchanged until Backward.
  nn::ConstMatrixView Forward(nn::ConstMatrixView z, nn::ConstMatrixView x,
                              std::span<const int64_t> step, int64_t per_latent);
  // Given d_out (pairs x out) of the last Forward: the weight gradients accumulate into the
  // ParamSet, d_z (z.rows x latent) is overwritten.
  void Backward(nn::ConstMatrixView d_out, nn::MatrixView d_z);

  nn::Mlp& mlp() { return *mlp_; }
  const nn::Mlp& mlp() const { return *mlp_; }

 private:
  nn::Activation LayerActivation(int l) const;

  std::unique_ptr<nn::Mlp> mlp_;
  int64_t latent_;
  nn::ConstMatrixView z_, x_;
  std::span<const int64_t> step_;
  int64_t per_latent_ = 0, pairs_ = 0;
  std::vector<nn::RowMatrix> out_;  // out_[l]: (pairs x dims[l+1]), layer l after activation
  nn::RowMatrix per_latent_rows_, per_step_rows_;  // Wz z and Wx x + b; then their gradients
  nn::RowMatrix grad_a_, grad_b_;                  // (pairs x max width) gradient ping-pong
};

}  // namespace apb::rl
