// Running mean and variance of a stream of row vectors (Chan et al.'s parallel update, as
// baselines' RunningMeanStd, which VariBAD's policy normalises its state, belief and reward
// inputs with; baselines.md §6.2). Sums in double in row order.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace apb::h5 {
class File;
}

namespace apb::rl {

class RunningNorm {
 public:
  explicit RunningNorm(int64_t dim);

  // Folds in `rows` rows of dim values (row-major).
  void Update(const float* x, int64_t rows);
  // y (rows x dim) = (x - mean) / sqrt(var + 1e-8), clipped to ±clip (0: no clip).
  void Normalize(const float* x, int64_t rows, float clip, float* y, int64_t ld_y) const;
  // x / sqrt(var + 1e-8) for dim 1 (return-based reward scaling), clipped to ±clip.
  float Scale(float x, float clip) const;

  const std::vector<double>& mean() const { return mean_; }
  const std::vector<double>& var() const { return var_; }
  double count() const { return count_; }

  void Save(h5::File& f, const std::string& group) const;
  void Load(const h5::File& f, const std::string& group);

 private:
  int64_t dim_;
  double count_ = 1e-4;  // the reference's initial count
  std::vector<double> mean_, var_;
};

}  // namespace apb::rl
