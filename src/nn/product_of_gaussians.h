// The product of diagonal Gaussian factors, per task: PEARL's posterior q(z | c) over a task's
// context transitions c_1..c_n, each mapped by the encoder to a factor N(mean_n, var_n):
//   var = 1 / sum_n (1 / var_n),  mean = var * sum_n mean_n / var_n
// (Rakelly et al. 2019, Appendix; oyster's agent.py clamps var_n >= 1e-7 before this, the
// encoder's job here). Parameterised by variances, as the encoder's softplus outputs them.
// Tasks are row ranges [offsets[k], offsets[k+1]) of the factor matrices, so contexts may
// differ in length (evaluation contexts of episodes that terminated early). Sums run in row
// order in double within a task, tasks in parallel: the same bits on any thread count.
#pragma once

#include <cstdint>
#include <span>

#include "nn/tensor.h"

namespace apb::nn {

// mean, var (rows x dim) with rows = offsets.back(); out_mean, out_var (tasks x dim) with
// tasks = offsets.size() - 1, OVERWRITTEN. Every task needs at least one row and every var
// must be positive (apb::Error otherwise).
void ProductOfGaussians(ConstMatrixView mean, ConstMatrixView var,
                        std::span<const int64_t> offsets, MatrixView out_mean, MatrixView out_var);

// Backward given d_out_mean, d_out_var (tasks x dim) at the out_mean, out_var of the forward:
// with precision weights w_n = 1 / var_n,
//   d_mean_n = d_out_mean * out_var / var_n,
//   d_var_n  = (d_out_var * out_var^2 + d_out_mean * out_var * (out_mean - mean_n)) / var_n^2.
// d_mean, d_var (rows x dim) are OVERWRITTEN; a null one is skipped.
void ProductOfGaussiansBackward(ConstMatrixView mean, ConstMatrixView var,
                                std::span<const int64_t> offsets, ConstMatrixView out_mean,
                                ConstMatrixView out_var, ConstMatrixView d_out_mean,
                                ConstMatrixView d_out_var, MatrixView d_mean, MatrixView d_var);

}  // namespace apb::nn
