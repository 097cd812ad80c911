// A learned lookup table (torch.nn.Embedding): row idx[r] of a (num x dim) table per input row.
// Meta-DT embeds each token's timestep this way and adds it to the return, state and action
// tokens (as GPT-2 adds its positional embedding). Backward is a scatter-add into the table
// (llm.c's encoder_backward): several rows with the same index sum into one table row.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "common/rng.h"
#include "nn/params.h"
#include "nn/tensor.h"

namespace apb::nn {

class Embedding {
 public:
  // Registers "<name>.weight" (num x dim) in `group` of `params`.
  Embedding(ParamSet& params, const std::string& name, int64_t num, int64_t dim, int group);

  // torch's default: every entry ~ N(0, 1) (scale 1), or N(0, scale^2).
  void InitNormal(float scale, Rng& rng);

  // y (rows x dim) += table[idx[r]] for every row r; apb::Error for an index outside [0, num)
  // (checked before anything is written). idx has y.rows entries.
  void AddForward(std::span<const int32_t> idx, MatrixView y) const;
  // table_grad[idx[r]] += d_y[r] (rows x dim), rows summed in row order whatever the threads;
  // nothing when the group is frozen.
  void Backward(std::span<const int32_t> idx, ConstMatrixView d_y);

  int64_t num() const { return num_; }
  int64_t dim() const { return dim_; }
  float* Table() { return params_->Value(table_); }  // (num x dim)
  const float* Table() const { return params_->Value(table_); }

 private:
  void CheckIndices(std::span<const int32_t> idx, int64_t rows, int64_t cols) const;

  ParamSet* params_;
  std::string name_;
  int64_t num_, dim_;
  int group_;
  int table_ = -1;
};

}  // namespace apb::nn
