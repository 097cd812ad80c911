// Diagonal Gaussians, one per row, and the backward of everything computed from them: the
// policy of MAML/ANIL/CAVIA and of VariBAD's PPO (state-independent log-std,
// nn/log_std_param.h), the latent of PEARL's encoder and VariBAD's belief, and the pre-squash
// distribution of SAC's actor (nn/tanh_gaussian.h). KL divergences: nn/gaussian_kl.h.
//
// Conventions for every function here and in gaussian_kl.h:
//  - A DiagGaussian is mean (rows x dim) and log_std (ls_rows x dim), where ls_rows divides rows
//    and row r reads log_std row r / (rows / ls_rows): ls_rows == rows for a state-dependent
//    log-std, num_tasks for a per-task parameter with rows grouped by task, 1 for one vector.
//  - Backward functions ACCUMULATE (+=) into their gradient outputs, unlike a layer's d_x: the
//    losses built from these terms are sums (PPO: ratio term + entropy bonus; MAML: surrogate
//    + KL), so several terms add into one buffer; zero it first. An output with null data is
//    skipped (a frozen log-std: LogStdParam::Grads()). A broadcast log-std's gradient sums its
//    rows in row order.
//  - Row blocks run in parallel, never splitting the rows that share a broadcast row, so every
//    result is the same bits on any thread count.
//  - Shapes are checked (apb::Error naming the argument); arithmetic is in double, stored as
//    float.
#pragma once

#include <cstdint>
#include <span>

#include "common/rng.h"
#include "nn/tensor.h"

namespace apb::nn {

struct DiagGaussian {
  ConstMatrixView mean;     // (rows x dim)
  ConstMatrixView log_std;  // (ls_rows x dim), ls_rows divides rows
};

// Gradient outputs of the same shapes as a DiagGaussian's views; null data skips one.
struct DiagGaussianGrad {
  MatrixView mean;     // (rows x dim)
  MatrixView log_std;  // (ls_rows x dim)
};

// eps (rows x dim) ~ N(0, I) in float from Rng::Normal. streams.size() divides rows; stream s
// fills rows [s * n, (s + 1) * n), n = rows / streams.size(), row after row: one stream per row
// (an environment's) or per task (rows grouped by task). Streams run in parallel; each
// advances by n * dim normal draws.
void SampleStandardNormal(std::span<Rng> streams, MatrixView eps);

// x (rows x dim) = mean + exp(log_std) * eps: the reparameterised sample.
void GaussianSample(const DiagGaussian& g, ConstMatrixView eps, MatrixView x);
// Backward of GaussianSample given d_x (rows x dim), eps held fixed:
// d.mean += d_x, d.log_std += d_x * exp(log_std) * eps.
void GaussianSampleBackward(const DiagGaussian& g, ConstMatrixView eps, ConstMatrixView d_x,
                            DiagGaussianGrad d);

// log_prob (rows x 1) = sum_j log N(x_j; mean_j, exp(log_std_j)^2).
void GaussianLogProb(const DiagGaussian& g, ConstMatrixView x, MatrixView log_prob);
// Backward given d_log_prob (rows x 1), with z = (x - mean) / std: d.mean += d * z / std,
// d.log_std += d * (z^2 - 1), d_x (rows x dim; null data skips) += -d * z / std.
void GaussianLogProbBackward(const DiagGaussian& g, ConstMatrixView x, ConstMatrixView d_log_prob,
                             DiagGaussianGrad d, MatrixView d_x);

// entropy (rows x 1) = sum_j (log_std_j + log(2 pi e) / 2); rows = entropy.rows.
void GaussianEntropy(ConstMatrixView log_std, MatrixView entropy);
// Backward given d_entropy (rows x 1): d_log_std (ls_rows x dim) += d_entropy.
void GaussianEntropyBackward(ConstMatrixView log_std, ConstMatrixView d_entropy,
                             MatrixView d_log_std);

}  // namespace apb::nn
