// apb bench-sim: env-steps/s of the batched simulator per family and thread count, next to the
// raw single-environment mj_step loop measured in the same process, and their ratio.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <unistd.h>

#include "common/error.h"
#include "sim/registry.h"
#include "sim/throughput.h"
#include "tool/commands.h"

namespace apb::tool {
namespace {

struct BenchSimOptions {
  std::vector<std::string> families;  // empty: every registered family
  int num_envs = 30;
  std::vector<int> threads = {1, 2};
  double seconds = 1.0;  // per measurement
  int reps = 3;          // medians over repetitions
  double action_std = 0;  // 0: uniform actions in [-1, 1]; else N(0, std^2) clipped
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void Validate(BenchSimOptions& o) {
  if (o.families.empty()) o.families = sim::FamilyNames();
  for (const auto& f : o.families) sim::GetFamily(f);  // throws with the valid names
  if (o.num_envs < 1) throw Error("--envs must be >= 1");
  if (o.seconds <= 0) throw Error("--seconds must be > 0");
  if (o.reps < 1) throw Error("--reps must be >= 1");
  if (!(o.action_std >= 0)) throw Error("--action-std must be >= 0");
  for (int t : o.threads)
    if (t < 1) throw Error("--threads values must be >= 1");
}

void Run(BenchSimOptions o) {
  Validate(o);
  std::printf("# apb bench-sim: %d envs, threads", o.num_envs);
  for (int t : o.threads) std::printf(" %d", t);
  char actions[64] = "uniform in [-1, 1]";
  if (o.action_std > 0)
    std::snprintf(actions, sizeof actions, "N(0, %g^2) clipped to [-1, 1]", o.action_std);
  std::printf(", %.2f s per measurement, median of %d reps, actions %s\n", o.seconds, o.reps,
              actions);
  std::printf("# ratio@t = batched / (t x raw / frame_skip), raw = the single-env mj_step loop;\n");
  std::printf("# load@t = batched / (t raw loops run at once): the same ratio with every core busy\n");
  std::printf("%-20s %12s", "family", "raw env-st/s");
  for (int t : o.threads) std::printf(" %11s@%d %7s@%d %6s@%d", "batch", t, "ratio", t, "load", t);
  std::printf("\n");
  const bool progress = isatty(fileno(stderr));
  for (const auto& family : o.families) {
    std::vector<double> raw;
    const size_t nt = o.threads.size();
    std::vector<std::vector<double>> batch(nt), ratio(nt), load(nt);
    for (int rep = 0; rep < o.reps; ++rep) {
      // raw and batched runs interleaved, so machine noise hits both alike
      const sim::ThroughputResult r =
          sim::MeasureRawStep(family, o.seconds, rep, 1, o.action_std);
      raw.push_back(r.env_steps_per_s);
      for (size_t k = 0; k < nt; ++k) {
        const int t = o.threads[k];
        const auto b = sim::MeasureBatch(family, o.num_envs, t, o.seconds, rep, o.action_std);
        batch[k].push_back(b.env_steps_per_s);
        ratio[k].push_back(sim::BatchEfficiency(b, r, t));
        const auto raw_t =
            t == 1 ? r : sim::MeasureRawStep(family, o.seconds, rep, t, o.action_std);
        load[k].push_back(b.env_steps_per_s / raw_t.env_steps_per_s);
      }
      if (progress) std::fprintf(stderr, "\r%s: rep %d/%d ", family.c_str(), rep + 1, o.reps);
    }
    if (progress) std::fprintf(stderr, "\r%*s\r", 40, "");
    std::printf("%-20s %12.0f", family.c_str(), Median(raw));
    for (size_t k = 0; k < nt; ++k)
      std::printf(" %13.0f %9.3f %8.3f", Median(batch[k]), Median(ratio[k]), Median(load[k]));
    std::printf("\n");
    std::fflush(stdout);
  }
}

}  // namespace

void RegisterBenchSim(CLI::App& app) {
  auto opts = std::make_shared<BenchSimOptions>();
  CLI::App* cmd = app.add_subcommand(
      "bench-sim", "Simulator throughput: batched env-steps/s vs the raw mj_step loop");
  cmd->add_option("--families", opts->families, "task families (default: all)");
  cmd->add_option("--envs", opts->num_envs, "environments in the batch")->capture_default_str();
  cmd->add_option("--threads", opts->threads, "thread counts to measure")->capture_default_str();
  cmd->add_option("--seconds", opts->seconds, "seconds per measurement")->capture_default_str();
  cmd->add_option("--reps", opts->reps, "repetitions (medians are printed)")->capture_default_str();
  cmd->add_option("--action-std", opts->action_std,
                  "Gaussian actions of this std, clipped to [-1, 1], as a fresh Gaussian policy "
                  "sends (default 0: uniform in [-1, 1])")
      ->capture_default_str();
  cmd->callback([opts] { Run(*opts); });
}

}  // namespace apb::tool
