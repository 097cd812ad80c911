#include "nn/gaussian_head.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/error.h"
#include "nn/row_blocks.h"

namespace apb::nn {
void LogStdBounds::Validate() const {
  if (!(std::isfinite(min) && std::isfinite(max) && min < max)) {
    throw Error("nn: LogStdBounds needs finite min < max, got [" + std::to_string(min) + ", " +
                std::to_string(max) + "]");
  }
}

void SplitMeanLogStd(ConstMatrixView out, LogStdBounds bounds, MatrixView mean,
                     MatrixView log_std) {
  const int64_t rows = mean.rows, dim = mean.cols;
  CheckShape("SplitMeanLogStd mean", mean, rows, dim);
  CheckShape("SplitMeanLogStd out", out, rows, 2 * dim);
  CheckShape("SplitMeanLogStd log_std", log_std, rows, dim);
  internal::ForRowBlocks(rows, 1, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* o = out.Row(r);
      std::memcpy(mean.Row(r), o, dim * sizeof(float));
      for (int64_t j = 0; j < dim; ++j)
        log_std.Row(r)[j] = std::clamp(o[dim + j], bounds.min, bounds.max);
    }
  });
}

void JoinMeanLogStdGrad(ConstMatrixView out, LogStdBounds bounds, ConstMatrixView d_mean,
                        ConstMatrixView d_log_std, MatrixView d_out) {
  const int64_t rows = d_mean.rows, dim = d_mean.cols;
  CheckShape("JoinMeanLogStdGrad d_mean", d_mean, rows, dim);
  CheckShape("JoinMeanLogStdGrad out", out, rows, 2 * dim);
  CheckShape("JoinMeanLogStdGrad d_log_std", d_log_std, rows, dim);
  CheckShape("JoinMeanLogStdGrad d_out", d_out, rows, 2 * dim);
  internal::ForRowBlocks(rows, 1, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      float* d = d_out.Row(r);
      std::memcpy(d, d_mean.Row(r), dim * sizeof(float));
      for (int64_t j = 0; j < dim; ++j)
        d[dim + j] = bounds.Contains(out.Row(r)[dim + j]) ? d_log_std.Row(r)[j] : 0.0f;
    }
  });
}

void ClampLogStd(ConstMatrixView raw, LogStdBounds bounds, MatrixView log_std) {
  CheckShape("ClampLogStd raw", raw, raw.rows, raw.cols);
  CheckShape("ClampLogStd log_std", log_std, raw.rows, raw.cols);
  for (int64_t i = 0; i < raw.rows * raw.cols; ++i)
    log_std.data[i] = std::clamp(raw.data[i], bounds.min, bounds.max);
}

void ClampLogStdBackward(ConstMatrixView raw, LogStdBounds bounds, ConstMatrixView d_log_std,
                         MatrixView d_raw) {
  CheckShape("ClampLogStdBackward raw", raw, raw.rows, raw.cols);
  CheckShape("ClampLogStdBackward d_log_std", d_log_std, raw.rows, raw.cols);
  CheckShape("ClampLogStdBackward d_raw", d_raw, raw.rows, raw.cols);
  for (int64_t i = 0; i < raw.rows * raw.cols; ++i)
    if (bounds.Contains(raw.data[i])) d_raw.data[i] += d_log_std.data[i];
}

}  // namespace apb::nn
