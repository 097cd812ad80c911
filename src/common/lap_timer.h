// Splits a stretch of work into stages by wall time: each Lap adds the time since the
// previous lap (or since construction) to one stage's total.
#pragma once

#include <chrono>

namespace apb {

class LapTimer {
 public:
  void Lap(double* total) {
    const auto now = Clock::now();
    *total += std::chrono::duration<double>(now - last_).count();
    last_ = now;
  }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point last_ = Clock::now();
};

}  // namespace apb
