#include "nn/diag_gaussian.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <string>

#include "nn/row_blocks.h"

namespace apb::nn {
namespace {

using internal::BroadcastSum;
using internal::CheckOptional;
using internal::ForRowBlocks;
using internal::SharedRun;
using internal::SourceRow;

constexpr double kHalfLog2Pi = 0.91893853320467274178;  // log(2 pi) / 2

// The run of rows sharing a log_std row, after checking mean and log_std.
int64_t CheckGaussian(const char* fn, const char* mean_what, const char* log_std_what,
                      const DiagGaussian& g) {
  CheckShape(mean_what, g.mean, g.mean.rows, g.mean.cols);
  CheckShape(log_std_what, g.log_std, g.log_std.rows, g.mean.cols);
  return SharedRun(fn, g.mean.rows, {g.log_std.rows});
}

}  // namespace

void SampleStandardNormal(std::span<Rng> streams, MatrixView eps) {
  CheckShape("SampleStandardNormal eps", eps, eps.rows, eps.cols);
  const int64_t num = static_cast<int64_t>(streams.size());
  if (num <= 0 || eps.rows % num != 0) {
    throw Error("nn: SampleStandardNormal: " + std::to_string(num) + " streams for " +
                std::to_string(eps.rows) + " rows");
  }
  const int64_t per_stream = eps.rows / num * eps.cols;
  auto fill = [&](int64_t s) {
    float* out = eps.data + s * per_stream;
    for (int64_t i = 0; i < per_stream; ++i) out[i] = static_cast<float>(streams[s].Normal());
  };
  if (num == 1) return fill(0);
  tbb::parallel_for(int64_t{0}, num, fill);
}

void GaussianSample(const DiagGaussian& g, ConstMatrixView eps, MatrixView x) {
  const int64_t run =
      CheckGaussian("GaussianSample", "GaussianSample mean", "GaussianSample log_std", g);
  const int64_t rows = g.mean.rows, dim = g.mean.cols;
  CheckShape("GaussianSample eps", eps, rows, dim);
  CheckShape("GaussianSample x", x, rows, dim);
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* m = g.mean.Row(r);
      const float* l = g.log_std.Row(SourceRow(r, rows, g.log_std.rows));
      for (int64_t j = 0; j < dim; ++j) {
        x.Row(r)[j] = static_cast<float>(m[j] + std::exp(double(l[j])) * eps.Row(r)[j]);
      }
    }
  });
}

void GaussianSampleBackward(const DiagGaussian& g, ConstMatrixView eps, ConstMatrixView d_x,
                            DiagGaussianGrad d) {
  const int64_t run = CheckGaussian("GaussianSampleBackward", "GaussianSampleBackward mean",
                                    "GaussianSampleBackward log_std", g);
  const int64_t rows = g.mean.rows, dim = g.mean.cols;
  CheckShape("GaussianSampleBackward eps", eps, rows, dim);
  CheckShape("GaussianSampleBackward d_x", d_x, rows, dim);
  CheckOptional("GaussianSampleBackward d.mean", d.mean, rows, dim);
  CheckOptional("GaussianSampleBackward d.log_std", d.log_std, g.log_std.rows, dim);
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t j = 0; j < dim; ++j) {
      BroadcastSum d_log_std(d.log_std, rows, j);
      for (int64_t r = r0; r < r1; ++r) {
        const double dx = d_x.Row(r)[j];
        const double std = std::exp(double(g.log_std.Row(SourceRow(r, rows, g.log_std.rows))[j]));
        if (d.mean.data != nullptr) d.mean.Row(r)[j] += static_cast<float>(dx);
        d_log_std.Add(r, dx * std * eps.Row(r)[j]);
      }
    }
  });
}

void GaussianLogProb(const DiagGaussian& g, ConstMatrixView x, MatrixView log_prob) {
  const int64_t run =
      CheckGaussian("GaussianLogProb", "GaussianLogProb mean", "GaussianLogProb log_std", g);
  const int64_t rows = g.mean.rows, dim = g.mean.cols;
  CheckShape("GaussianLogProb x", x, rows, dim);
  CheckShape("GaussianLogProb log_prob", log_prob, rows, 1);
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* m = g.mean.Row(r);
      const float* l = g.log_std.Row(SourceRow(r, rows, g.log_std.rows));
      double sum = 0;
      for (int64_t j = 0; j < dim; ++j) {
        const double z = (double(x.Row(r)[j]) - m[j]) * std::exp(-double(l[j]));
        sum += -0.5 * z * z - l[j] - kHalfLog2Pi;
      }
      log_prob.data[r] = static_cast<float>(sum);
    }
  });
}

void GaussianLogProbBackward(const DiagGaussian& g, ConstMatrixView x, ConstMatrixView d_log_prob,
                             DiagGaussianGrad d, MatrixView d_x) {
  const int64_t run = CheckGaussian("GaussianLogProbBackward", "GaussianLogProbBackward mean",
                                    "GaussianLogProbBackward log_std", g);
  const int64_t rows = g.mean.rows, dim = g.mean.cols;
  CheckShape("GaussianLogProbBackward x", x, rows, dim);
  CheckShape("GaussianLogProbBackward d_log_prob", d_log_prob, rows, 1);
  CheckOptional("GaussianLogProbBackward d.mean", d.mean, rows, dim);
  CheckOptional("GaussianLogProbBackward d.log_std", d.log_std, g.log_std.rows, dim);
  CheckOptional("GaussianLogProbBackward d_x", d_x, rows, dim);
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t j = 0; j < dim; ++j) {
      BroadcastSum d_log_std(d.log_std, rows, j);
      for (int64_t r = r0; r < r1; ++r) {
        const double dp = d_log_prob.data[r];
        const double l = g.log_std.Row(SourceRow(r, rows, g.log_std.rows))[j];
        const double inv_std = std::exp(-l);
        const double z = (double(x.Row(r)[j]) - g.mean.Row(r)[j]) * inv_std;
        if (d.mean.data != nullptr) d.mean.Row(r)[j] += static_cast<float>(dp * z * inv_std);
        if (d_x.data != nullptr) d_x.Row(r)[j] += static_cast<float>(-dp * z * inv_std);
        d_log_std.Add(r, dp * (z * z - 1));
      }
    }
  });
}

void GaussianEntropy(ConstMatrixView log_std, MatrixView entropy) {
  CheckShape("GaussianEntropy log_std", log_std, log_std.rows, log_std.cols);
  CheckShape("GaussianEntropy entropy", entropy, entropy.rows, 1);
  const int64_t rows = entropy.rows;
  const int64_t run = SharedRun("GaussianEntropy", rows, {log_std.rows});
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* l = log_std.Row(SourceRow(r, rows, log_std.rows));
      double sum = 0;
      for (int64_t j = 0; j < log_std.cols; ++j) sum += double(l[j]) + kHalfLog2Pi + 0.5;
      entropy.data[r] = static_cast<float>(sum);
    }
  });
}

void GaussianEntropyBackward(ConstMatrixView log_std, ConstMatrixView d_entropy,
                             MatrixView d_log_std) {
  CheckShape("GaussianEntropyBackward d_entropy", d_entropy, d_entropy.rows, 1);
  CheckOptional("GaussianEntropyBackward d_log_std", d_log_std, log_std.rows, log_std.cols);
  const int64_t rows = d_entropy.rows;
  const int64_t run = SharedRun("GaussianEntropyBackward", rows, {log_std.rows});
  ForRowBlocks(rows, run, [&](int64_t r0, int64_t r1) {
    for (int64_t j = 0; j < log_std.cols; ++j) {
      BroadcastSum sum(d_log_std, rows, j);
      for (int64_t r = r0; r < r1; ++r) sum.Add(r, d_entropy.data[r]);
    }
  });
}

}  // namespace apb::nn
