// Vector operations on flat float vectors laid out like a ParamSet slab (or any span): the
// algebra of MAML's inner step (θ' = θ - α∇L) and of a trust-region solver on θ (conjugate
// gradient, step scaling, line search) for MAML/ANIL/CAVIA-TRPO.
// Reductions accumulate in double over 8 interleaved lanes that are combined in a fixed order:
// the same bits on any thread count (they run serially), and the lanes let the loop vectorise
// without -ffast-math. Elementwise updates split over threads (any split gives the same bits).
// Sizes must match; a mismatch throws apb::Error naming the operation.
#pragma once

#include <span>

namespace apb::nn {

// sum_i x_i y_i, in double.
double Dot(std::span<const float> x, std::span<const float> y);
// sqrt(sum_i x_i^2), in double.
double Norm(std::span<const float> x);
// y (n) += a * x (n).
void Axpy(float a, std::span<const float> x, std::span<float> y);
// x (n) *= a.
void Scale(float a, std::span<float> x);

}  // namespace apb::nn
