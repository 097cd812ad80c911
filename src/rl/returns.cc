#include "rl/returns.h"

#include <cmath>
#include <string>

#include "common/error.h"

namespace apb::rl {
namespace {

void CheckSizes(const RolloutShape& shape, std::initializer_list<size_t> sizes) {
  for (size_t s : sizes)
    if (s != static_cast<size_t>(shape.rows()))
      throw Error("returns: an array has " + std::to_string(s) + " rows, the rollout " +
                  std::to_string(shape.rows()) + " (" + std::to_string(shape.steps) + " steps x " +
                  std::to_string(shape.num_envs) + " environments)");
}

}  // namespace

void DiscountedReturns(const RolloutShape& shape, std::span<const float> reward,
                       std::span<const uint8_t> terminated, std::span<const uint8_t> truncated,
                       std::span<const float> next_value, double gamma, std::span<float> returns) {
  CheckSizes(shape, {reward.size(), terminated.size(), truncated.size(), returns.size()});
  const bool bootstrap = !next_value.empty();
  if (bootstrap) CheckSizes(shape, {next_value.size()});
  const int n = shape.num_envs;
  for (int e = 0; e < n; ++e) {
    double g = 0.0;  // the return of the row after this one, within the episode
    for (int64_t t = shape.steps - 1; t >= 0; --t) {
      const int64_t i = t * n + e;
      const bool last_row = t == shape.steps - 1;
      if (terminated[i]) {
        g = 0.0;
      } else if (truncated[i] || last_row) {
        g = bootstrap ? next_value[i] : 0.0;
      }
      g = reward[i] + gamma * g;
      returns[i] = static_cast<float>(g);
    }
  }
}

void Gae(const RolloutShape& shape, std::span<const float> reward, std::span<const float> value,
         std::span<const float> next_value, std::span<const uint8_t> terminated,
         std::span<const uint8_t> truncated, double gamma, double lambda,
         std::span<float> advantages, std::span<float> returns) {
  CheckSizes(shape, {reward.size(), value.size(), next_value.size(), terminated.size(),
                     truncated.size(), advantages.size(), returns.size()});
  const int n = shape.num_envs;
  for (int e = 0; e < n; ++e) {
    double a = 0.0;  // A of the next row, within the episode
    for (int64_t t = shape.steps - 1; t >= 0; --t) {
      const int64_t i = t * n + e;
      const bool done = terminated[i] || truncated[i];
      if (done || t == shape.steps - 1) a = 0.0;  // nothing follows within this rollout
      const double next = terminated[i] ? 0.0 : next_value[i];
      const double delta = reward[i] + gamma * next - value[i];
      a = delta + gamma * lambda * a;
      advantages[i] = static_cast<float>(a);
      returns[i] = static_cast<float>(a + value[i]);
    }
  }
}

void NormalizeInPlace(std::span<float> x, double eps) {
  if (x.empty()) return;
  double sum = 0.0, sq = 0.0;
  for (float v : x) sum += v;
  const double mean = sum / x.size();
  for (float v : x) sq += (v - mean) * (v - mean);
  const double sd = std::sqrt(sq / x.size());
  for (float& v : x) v = static_cast<float>((v - mean) / (sd + eps));
}

}  // namespace apb::rl
