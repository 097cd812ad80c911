// Small helpers the algorithms' network setup shares.
#pragma once

#include <cstdint>
#include <vector>

#include "nn/adam.h"

namespace apb::rl {

// The layer widths of an MLP: input, the hidden widths, output.
inline std::vector<int64_t> MlpDims(int64_t in, const std::vector<int64_t>& hidden, int64_t out) {
  std::vector<int64_t> d = {in};
  d.insert(d.end(), hidden.begin(), hidden.end());
  d.push_back(out);
  return d;
}

// Adam with its defaults but this learning rate.
inline nn::AdamConfig AdamWithLr(float lr) {
  nn::AdamConfig c;
  c.learning_rate = lr;
  return c;
}

}  // namespace apb::rl
