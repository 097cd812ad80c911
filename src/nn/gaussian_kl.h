// Closed-form KL divergences between diagonal Gaussians, per row, with their gradients w.r.t.
// both arguments: TRPO's constraint KL(π_old ‖ π_θ') in MAML/ANIL/CAVIA, VariBAD's
// KL(q_t ‖ q_{t-1}) between consecutive beliefs, and the KL(q(z|c) ‖ N(0, I)) that PEARL and
// VariBAD's first step penalise. Shapes, broadcasting, accumulation and determinism as in
// nn/diag_gaussian.h (both arguments may broadcast their log-std differently; their row counts
// must nest).
#pragma once

#include "nn/diag_gaussian.h"

namespace apb::nn {

// kl (rows x 1) = KL(p ‖ q) = sum_j [log_std_q - log_std_p + (std_p^2 + (mean_p - mean_q)^2)
// / (2 std_q^2) - 1/2].
void GaussianKl(const DiagGaussian& p, const DiagGaussian& q, MatrixView kl);
// Backward given d_kl (rows x 1), accumulating into d_p and d_q (null data skips any part):
// with diff = mean_p - mean_q and var = std^2,
//   d_p.mean += d diff / var_q,  d_p.log_std += d (var_p / var_q - 1),
//   d_q.mean -= d diff / var_q,  d_q.log_std += d (1 - (var_p + diff^2) / var_q).
void GaussianKlBackward(const DiagGaussian& p, const DiagGaussian& q, ConstMatrixView d_kl,
                        DiagGaussianGrad d_p, DiagGaussianGrad d_q);

// kl (rows x 1) = KL(g ‖ N(0, I)) = sum_j [(std^2 + mean^2) / 2 - log_std - 1/2].
void GaussianKlToStandard(const DiagGaussian& g, MatrixView kl);
// Backward given d_kl (rows x 1): d.mean += d mean, d.log_std += d (std^2 - 1).
void GaussianKlToStandardBackward(const DiagGaussian& g, ConstMatrixView d_kl, DiagGaussianGrad d);

}  // namespace apb::nn
