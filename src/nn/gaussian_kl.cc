#include "nn/gaussian_kl.h"

#include <cmath>

#include "nn/row_blocks.h"

namespace apb::nn {
namespace {

using internal::BroadcastSum;
using internal::CheckOptional;
using internal::ForRowBlocks;
using internal::SharedRun;
using internal::SourceRow;

// One dimension of one row of KL(p ‖ q), in double.
struct KlTerms {
  double diff, var_p, var_q, log_ratio;  // mean_p - mean_q, std_p^2, std_q^2, log_std_q - log_std_p
  KlTerms(const DiagGaussian& p, const DiagGaussian& q, int64_t r, int64_t j) {
    const int64_t rows = p.mean.rows;
    const double lp = p.log_std.Row(SourceRow(r, rows, p.log_std.rows))[j];
    const double lq = q.log_std.Row(SourceRow(r, rows, q.log_std.rows))[j];
    diff = double(p.mean.Row(r)[j]) - q.mean.Row(r)[j];
    var_p = std::exp(2 * lp);
    var_q = std::exp(2 * lq);
    log_ratio = lq - lp;
  }
};

// The run of rows sharing a log-std row of p or q, after checking both.
int64_t CheckPair(const char* fn, const DiagGaussian& p, const DiagGaussian& q) {
  const int64_t rows = p.mean.rows, dim = p.mean.cols;
  CheckShape("GaussianKl p.mean", p.mean, rows, dim);
  CheckShape("GaussianKl q.mean", q.mean, rows, dim);
  CheckShape("GaussianKl p.log_std", p.log_std, p.log_std.rows, dim);
  CheckShape("GaussianKl q.log_std", q.log_std, q.log_std.rows, dim);
  return SharedRun(fn, rows, {p.log_std.rows, q.log_std.rows});
}

}  // namespace

void GaussianKl(const DiagGaussian& p, const DiagGaussian& q, MatrixView kl) {
  const int64_t run = CheckPair("GaussianKl", p, q);
  const int64_t rows = p.mean.rows, dim = p.mean.cols;
  CheckShape("GaussianKl kl", kl, rows, 1);
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      double sum = 0;
      for (int64_t j = 0; j < dim; ++j) {
        const KlTerms t(p, q, r, j);
        sum += t.log_ratio + (t.var_p + t.diff * t.diff) / (2 * t.var_q) - 0.5;
      }
      kl.data[r] = static_cast<float>(sum);
    }
  });
}

void GaussianKlBackward(const DiagGaussian& p, const DiagGaussian& q, ConstMatrixView d_kl,
                        DiagGaussianGrad d_p, DiagGaussianGrad d_q) {
  const int64_t run = CheckPair("GaussianKlBackward", p, q);
  const int64_t rows = p.mean.rows, dim = p.mean.cols;
  CheckShape("GaussianKlBackward d_kl", d_kl, rows, 1);
  CheckOptional("GaussianKlBackward d_p.mean", d_p.mean, rows, dim);
  CheckOptional("GaussianKlBackward d_q.mean", d_q.mean, rows, dim);
  CheckOptional("GaussianKlBackward d_p.log_std", d_p.log_std, p.log_std.rows, dim);
  CheckOptional("GaussianKlBackward d_q.log_std", d_q.log_std, q.log_std.rows, dim);
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t j = 0; j < dim; ++j) {
      BroadcastSum d_lp(d_p.log_std, rows, j), d_lq(d_q.log_std, rows, j);
      for (int64_t r = r0; r < r1; ++r) {
        const KlTerms t(p, q, r, j);
        const double d = d_kl.data[r];
        const double d_mean = d * t.diff / t.var_q;
        if (d_p.mean.data != nullptr) d_p.mean.Row(r)[j] += static_cast<float>(d_mean);
        if (d_q.mean.data != nullptr) d_q.mean.Row(r)[j] -= static_cast<float>(d_mean);
        d_lp.Add(r, d * (t.var_p / t.var_q - 1));
        d_lq.Add(r, d * (1 - (t.var_p + t.diff * t.diff) / t.var_q));
      }
    }
  });
}

void GaussianKlToStandard(const DiagGaussian& g, MatrixView kl) {
  const int64_t rows = g.mean.rows, dim = g.mean.cols;
  CheckShape("GaussianKlToStandard mean", g.mean, rows, dim);
  CheckShape("GaussianKlToStandard log_std", g.log_std, g.log_std.rows, dim);
  CheckShape("GaussianKlToStandard kl", kl, rows, 1);
  const int64_t run = SharedRun("GaussianKlToStandard", rows, {g.log_std.rows});
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* l = g.log_std.Row(SourceRow(r, rows, g.log_std.rows));
      double sum = 0;
      for (int64_t j = 0; j < dim; ++j) {
        const double m = g.mean.Row(r)[j];
        sum += 0.5 * (std::exp(2.0 * l[j]) + m * m) - l[j] - 0.5;
      }
      kl.data[r] = static_cast<float>(sum);
    }
  });
}

void GaussianKlToStandardBackward(const DiagGaussian& g, ConstMatrixView d_kl, DiagGaussianGrad d) {
  const int64_t rows = g.mean.rows, dim = g.mean.cols;
  CheckShape("GaussianKlToStandardBackward mean", g.mean, rows, dim);
  CheckShape("GaussianKlToStandardBackward log_std", g.log_std, g.log_std.rows, dim);
  CheckShape("GaussianKlToStandardBackward d_kl", d_kl, rows, 1);
  CheckOptional("GaussianKlToStandardBackward d.mean", d.mean, rows, dim);
  CheckOptional("GaussianKlToStandardBackward d.log_std", d.log_std, g.log_std.rows, dim);
  const int64_t run = SharedRun("GaussianKlToStandardBackward", rows, {g.log_std.rows});
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t j = 0; j < dim; ++j) {
      BroadcastSum d_log_std(d.log_std, rows, j);
      for (int64_t r = r0; r < r1; ++r) {
        const double dk = d_kl.data[r];
        const double l = g.log_std.Row(SourceRow(r, rows, g.log_std.rows))[j];
        if (d.mean.data != nullptr) d.mean.Row(r)[j] += static_cast<float>(dk * g.mean.Row(r)[j]);
        d_log_std.Add(r, dk * (std::exp(2 * l) - 1));
      }
    }
  });
}

}  // namespace apb::nn
