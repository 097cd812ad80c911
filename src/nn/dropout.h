// Inverted dropout (torch.nn.Dropout): in training each element is kept with probability 1 - p
// and scaled by 1 / (1 - p), so its expectation is unchanged; at evaluation it is the identity.
// Row r of a call draws from its own stream Rng(seed, r) (32 bits per element), so the mask
// depends on (seed, row, column) only, never on the thread split (Meta-DT's dropout 0.1 with
// per-row random streams).
// The caller passes a fresh seed per call site and step (DropoutSeed).
#pragma once

#include <cstdint>

#include "nn/tensor.h"

namespace apb::nn {

struct DropoutConfig {
  float p = 0.0f;         // drop probability, in [0, 1)
  bool training = false;  // false: identity
  bool active() const { return training && p > 0.0f; }
  void Validate() const;  // apb::Error for p outside [0, 1)
};

// A seed for one dropout site at one step: distinct (seed, step, site) give unrelated masks.
uint64_t DropoutSeed(uint64_t seed, uint64_t step, uint64_t site);

// y (rows x cols) = x * keep, keep (rows x cols) = 0 or 1 / (1 - p), written only when active
// (inactive: y = x). x and y may alias.
void DropoutForward(const DropoutConfig& config, uint64_t seed, ConstMatrixView x, MatrixView y,
                    MatrixView keep);

// d_x (count) = d_y * keep when active, d_y otherwise. d_x and d_y may alias.
void DropoutBackward(const DropoutConfig& config, int64_t count, const float* keep,
                     const float* d_y, float* d_x);

}  // namespace apb::nn
