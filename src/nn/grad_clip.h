// Global gradient-norm clipping with torch.nn.utils.clip_grad_norm_'s semantics: the L2 norm
// over all the gradients given, and if max_norm / (norm + 1e-6) < 1 every gradient is scaled by
// that factor. VariBAD clips its policy (0.5) and encoder/decoder (1.0), Meta-DT its world model
// (1.0) and transformer (0.25). The norm sums in double in slab order (nn/flat_ops.h), so it
// does not depend on the thread count. A non-finite norm leaves the gradients as they are and is
// returned, for the caller to count (torch would write NaNs into every gradient instead).
#pragma once

#include <span>

#include "nn/params.h"

namespace apb::nn {

// Returns the norm before clipping. max_norm must be positive (apb::Error otherwise).
double ClipGradNorm(float max_norm, std::span<float> grads);

// The same over the given groups of params.grads() (every unfrozen group when `groups` is
// empty; frozen groups take no step, so their gradients are not part of the norm).
double ClipGradNorm(float max_norm, std::span<const int> groups, ParamSet& params);
double ClipGradNorm(float max_norm, ParamSet& params);

// The global gradient norm alone, over the same groups.
double GradNorm(std::span<const int> groups, const ParamSet& params);

}  // namespace apb::nn
