// The state-dependent log-std head: a network's output [mean | log_std] (rows x 2 dim) split into
// mean and log_std clamped to [min, max] (SAC and PEARL's actor: [-20, 2], rlkit and Spinning
// Up), and its gradient joined back. The clamp's gradient is torch.clamp's: it passes where
// min <= raw <= max and is zero outside. nn/tanh_gaussian.h builds SAC's actor on it; the
// clamp alone bounds a state-independent log-std too (pytorch-maml-rl's min std 1e-6).
#pragma once

#include "nn/tensor.h"

namespace apb::nn {

struct LogStdBounds {
  float min = -20.0f;
  float max = 2.0f;
  void Validate() const;  // min < max, both finite
  // Where the clamp passes its gradient (torch.clamp: bounds included).
  bool Contains(float raw) const { return raw >= min && raw <= max; }
};

// mean (rows x dim) = out[:, :dim]; log_std (rows x dim) = clamp(out[:, dim:], min, max).
void SplitMeanLogStd(ConstMatrixView out, LogStdBounds bounds, MatrixView mean, MatrixView log_std);
// d_out (rows x 2 dim) is OVERWRITTEN (it feeds a layer's Backward) with [d_mean | d_log_std
// masked by the clamp]; `out` is the raw network output the split read.
void JoinMeanLogStdGrad(ConstMatrixView out, LogStdBounds bounds, ConstMatrixView d_mean,
                        ConstMatrixView d_log_std, MatrixView d_out);

// log_std (rows x dim) = clamp(raw, min, max); raw and log_std may alias.
void ClampLogStd(ConstMatrixView raw, LogStdBounds bounds, MatrixView log_std);
// d_raw (rows x dim) += d_log_std where min <= raw <= max (accumulates, as a parameter's
// gradient does).
void ClampLogStdBackward(ConstMatrixView raw, LogStdBounds bounds, ConstMatrixView d_log_std,
                         MatrixView d_raw);

}  // namespace apb::nn
