#include "rl/test_episodes_file.h"

#include <cstdio>
#include <fstream>

#include "common/atomic_file.h"
#include "common/error.h"

namespace apb::rl {

void WriteTestEpisodesCsv(const std::string& path, const std::vector<EvalPoint>& curve,
                          const std::vector<double>& test_params, int episodes, int horizon,
                          const std::vector<std::vector<double>>& returns, const std::string& who) {
  APB_CHECK(returns.size() == curve.size());
  const size_t k = static_cast<size_t>(episodes);
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp);
    out << "train_env_steps,test_param,episode,test_steps,return\n";
    for (size_t i = 0; i < curve.size(); ++i) {
      APB_CHECK(returns[i].size() == test_params.size() * k);
      for (size_t t = 0; t < test_params.size(); ++t)
        for (size_t e = 0; e < k; ++e) {
          char line[160];
          std::snprintf(line, sizeof line, "%lld,%.6g,%zu,%lld,%.6f\n",
                        static_cast<long long>(curve[i].step), test_params[t], e + 1,
                        static_cast<long long>(e + 1) * horizon, returns[i][t * k + e]);
          out << line;
        }
    }
    if (!out.flush()) throw Error(who + ": cannot write " + tmp);
  });
}

}  // namespace apb::rl
