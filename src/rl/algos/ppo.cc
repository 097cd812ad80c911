#include "rl/algos/ppo.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "common/error.h"

namespace apb::rl {
namespace {

void CheckSizes(const char* what, size_t n, std::initializer_list<size_t> sizes) {
  for (size_t s : sizes) {
    if (s != n) {
      throw Error(std::string("ppo: ") + what + " spans of " + std::to_string(s) + " and " +
                  std::to_string(n) + " rows differ");
    }
  }
}

// The error e(x) and its derivative.
double Err(double x, bool huber) {
  if (!huber) return x * x;
  return std::abs(x) < 1.0 ? 0.5 * x * x : std::abs(x) - 0.5;
}
double DErr(double x, bool huber) {
  if (!huber) return 2.0 * x;
  return std::abs(x) < 1.0 ? x : (x > 0 ? 1.0 : -1.0);
}

}  // namespace

double PpoPolicyLoss(std::span<const float> log_prob, std::span<const float> old_log_prob,
                     std::span<const float> advantage, double clip, std::span<float> d_log_prob) {
  const size_t n = log_prob.size();
  CheckSizes("policy loss", n, {old_log_prob.size(), advantage.size(), d_log_prob.size()});
  double loss = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double ratio = std::exp(double(log_prob[i]) - old_log_prob[i]);
    const double a = advantage[i];
    const double unclipped = ratio * a;
    const double clipped = std::clamp(ratio, 1.0 - clip, 1.0 + clip) * a;
    loss -= std::min(unclipped, clipped);
    d_log_prob[i] = unclipped <= clipped ? static_cast<float>(-unclipped / n) : 0.0f;
  }
  return n > 0 ? loss / n : 0.0;
}

double PpoValueLoss(std::span<const float> value, std::span<const float> old_value,
                    std::span<const float> ret, double clip, bool huber, bool clipped,
                    std::span<float> d_value) {
  const size_t n = value.size();
  CheckSizes("value loss", n, {old_value.size(), ret.size(), d_value.size()});
  double loss = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double v = value[i], x = v - ret[i];
    const double e = Err(x, huber);
    double d = DErr(x, huber);
    double term = e;
    if (clipped) {
      const double delta = v - old_value[i];
      const double xc = old_value[i] + std::clamp(delta, -clip, clip) - ret[i];
      const double ec = Err(xc, huber);
      if (ec > e) {
        term = ec;
        d = std::abs(delta) < clip ? DErr(xc, huber) : 0.0;
      }
    }
    loss += 0.5 * term;
    d_value[i] = static_cast<float>(0.5 * d / n);
  }
  return n > 0 ? loss / n : 0.0;
}

void PpoPermutation(int64_t n, Rng& rng, std::vector<int64_t>& perm) {
  perm.resize(n);
  std::iota(perm.begin(), perm.end(), int64_t{0});
  for (int64_t i = n - 1; i > 0; --i) std::swap(perm[i], perm[rng.Below(i + 1)]);
}

}  // namespace apb::rl
