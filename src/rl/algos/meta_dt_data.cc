#include "rl/algos/meta_dt_data.h"

#include <cmath>

#include "common/error.h"

namespace apb::rl {

SacRunConfig MetaDtSacConfig(const MetaDtDataConfig& c, const std::vector<double>& params,
                             int64_t steps, int num_threads) {
  SacRunConfig s;
  s.loop.family = c.family;
  s.loop.params = params;
  s.loop.steps = steps;
  s.loop.start_steps = c.start_steps;
  s.loop.buffer_size = c.buffer_size;
  s.loop.eval_every = c.checkpoint_every;
  s.loop.eval_episodes = c.eval_episodes;
  s.loop.never_terminate = true;  // the reference runs every family with done = False
  s.loop.seed = c.seed;
  s.loop.num_threads = num_threads;
  s.sac = c.sac;
  return s;
}

MediumCheckpoint ChooseMediumCheckpoint(std::span<const double> returns) {
  if (returns.empty()) throw Error("meta-dt collect: no checkpoint to choose the medium one from");
  MediumCheckpoint m;
  m.target = returns.front() + 0.5 * (returns.back() - returns.front());
  for (size_t i = 1; i < returns.size(); ++i)
    if (std::abs(returns[i] - m.target) < std::abs(returns[m.index] - m.target))
      m.index = static_cast<int>(i);
  return m;
}

int CollectEnvsFor(int episodes) {
  APB_CHECK(episodes >= 1);
  for (int n = std::min(episodes, 25); n > 1; --n)
    if (episodes % n == 0) return n;
  return 1;
}

}  // namespace apb::rl
