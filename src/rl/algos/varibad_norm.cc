#include "rl/algos/varibad_norm.h"

#include <algorithm>
#include <cmath>

#include "rl/checkpoint_io.h"

namespace apb::rl {

RunningNorm::RunningNorm(int64_t dim) : dim_(dim), mean_(dim, 0.0), var_(dim, 1.0) {}

void RunningNorm::Update(const float* x, int64_t rows) {
  if (rows <= 0) return;
  for (int64_t k = 0; k < dim_; ++k) {
    double m = 0.0;
    for (int64_t r = 0; r < rows; ++r) m += x[r * dim_ + k];
    m /= rows;
    double v = 0.0;
    for (int64_t r = 0; r < rows; ++r) v += (x[r * dim_ + k] - m) * (x[r * dim_ + k] - m);
    v /= rows;
    const double total = count_ + rows, delta = m - mean_[k];
    mean_[k] += delta * rows / total;
    var_[k] = (var_[k] * count_ + v * rows + delta * delta * count_ * rows / total) / total;
  }
  count_ += rows;
}

void RunningNorm::Normalize(const float* x, int64_t rows, float clip, float* y,
                            int64_t ld_y) const {
  for (int64_t r = 0; r < rows; ++r)
    for (int64_t k = 0; k < dim_; ++k) {
      double v = (x[r * dim_ + k] - mean_[k]) / std::sqrt(var_[k] + 1e-8);
      if (clip > 0) v = std::clamp(v, -double(clip), double(clip));
      y[r * ld_y + k] = static_cast<float>(v);
    }
}

float RunningNorm::Scale(float x, float clip) const {
  const double v = x / std::sqrt(var_[0] + 1e-8);
  return static_cast<float>(clip > 0 ? std::clamp(v, -double(clip), double(clip)) : v);
}

void RunningNorm::Save(h5::File& f, const std::string& g) const {
  WriteVector(f, g + "/count", std::vector<double>{count_});
  WriteVector(f, g + "/mean", mean_);
  WriteVector(f, g + "/var", var_);
}

void RunningNorm::Load(const h5::File& f, const std::string& g) {
  count_ = ReadVector<double>(f, g + "/count", {1})[0];
  mean_ = ReadVector<double>(f, g + "/mean", {hsize_t(dim_)});
  var_ = ReadVector<double>(f, g + "/var", {hsize_t(dim_)});
}

}  // namespace apb::rl
