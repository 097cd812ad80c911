#include "sim/throughput.h"

#include <algorithm>
#include <chrono>
#include <thread>
#include <vector>

#include "sim/batch_sim.h"
#include "sim/registry.h"

namespace apb::sim {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// A table of random actions (MeasureBatch's distribution), cycled through, so drawing them
// costs nothing in the loop.
std::vector<float> ActionTable(int rows, int act_dim, uint64_t seed, double action_std) {
  Rng rng(seed, 0xac7);
  std::vector<float> table(static_cast<size_t>(rows) * act_dim);
  for (float& a : table) {
    const double x = action_std > 0 ? rng.Normal() * action_std : rng.Uniform(-1.0, 1.0);
    a = static_cast<float>(std::clamp(x, -1.0, 1.0));
  }
  return table;
}

constexpr int kTableSteps = 64;

}  // namespace

ThroughputResult MeasureBatch(const std::string& family, int num_envs, int num_threads,
                              double seconds, uint64_t seed, double action_std) {
  const TaskFamily& f = GetFamily(family);
  Rng task_rng(seed, 0x7a5c);
  BatchSim sim({.family = family, .params = f.SampleTrainParams(num_envs, task_rng), .seed = seed,
                .num_threads = num_threads});
  const size_t row = static_cast<size_t>(num_envs) * sim.act_dim();
  const std::vector<float> table =
      ActionTable(kTableSteps * num_envs, sim.act_dim(), seed, action_std);
  auto step = [&](long k) {
    sim.Step({table.data() + (k % kTableSteps) * row, row}, num_envs, sim.act_dim());
  };
  for (long k = 0; k < 20; ++k) step(k);  // warm-up: caches, thread pool
  ThroughputResult r;
  const auto t0 = Clock::now();
  long batches = 0;
  do {
    for (int k = 0; k < 10; ++k) step(batches++);
  } while (SecondsSince(t0) < seconds);
  r.seconds = SecondsSince(t0);
  r.env_steps = batches * num_envs;
  r.env_steps_per_s = r.env_steps / r.seconds;
  r.mj_steps_per_s = r.env_steps_per_s * f.FrameSkip();
  return r;
}

namespace {

ThroughputResult RawLoop(const std::string& family, double seconds, uint64_t seed,
                         double action_std) {
  const TaskFamily& f = GetFamily(family);
  Rng rng(seed, 0);
  const double param = f.SampleTrainParams(1, rng)[0];
  ModelPtr nominal = LoadBundledModel(f.ModelName());
  ModelPtr task_model = CopyModel(*nominal);
  if (f.ChangesDynamics()) f.ApplyParam(param, SimOptions{}, *nominal, task_model.get());
  const mjModel* m = task_model.get();
  DataPtr data = MakeData(*m);
  mjData* d = data.get();
  const int nu = m->nu, frame_skip = f.FrameSkip(), horizon = f.Horizon();
  const std::vector<float> table = ActionTable(kTableSteps, nu, seed, action_std);
  auto reset = [&] {
    mj_resetData(m, d);
    f.ResetState(*m, rng, d);
    mj_forward(m, d);
  };
  int episode_steps = 0;
  auto env_step = [&](long k) {
    const float* a = table.data() + (k % kTableSteps) * nu;
    for (int j = 0; j < nu; ++j) d->ctrl[j] = a[j];  // table entries already lie in [-1, 1]
    for (int s = 0; s < frame_skip; ++s) mj_step(m, d);
    if (++episode_steps >= horizon || f.Terminated(*m, *d)) {
      episode_steps = 0;
      reset();
    }
  };
  reset();
  for (long k = 0; k < 200; ++k) env_step(k);
  ThroughputResult r;
  const auto t0 = Clock::now();
  long steps = 0;
  do {
    for (int k = 0; k < 100; ++k) env_step(steps++);
  } while (SecondsSince(t0) < seconds);
  r.seconds = SecondsSince(t0);
  r.env_steps = steps;
  r.env_steps_per_s = steps / r.seconds;
  r.mj_steps_per_s = r.env_steps_per_s * frame_skip;
  return r;
}

}  // namespace

ThroughputResult MeasureRawStep(const std::string& family, double seconds, uint64_t seed,
                                int num_copies, double action_std) {
  if (num_copies <= 1) return RawLoop(family, seconds, seed, action_std);
  std::vector<ThroughputResult> parts(num_copies);
  std::vector<std::thread> threads;
  for (int c = 0; c < num_copies; ++c)
    threads.emplace_back(
        [&, c] { parts[c] = RawLoop(family, seconds, seed + 1000 * c, action_std); });
  for (auto& t : threads) t.join();
  ThroughputResult sum;
  for (const auto& p : parts) {
    sum.env_steps += p.env_steps;
    sum.env_steps_per_s += p.env_steps_per_s;
    sum.mj_steps_per_s += p.mj_steps_per_s;
    sum.seconds = std::max(sum.seconds, p.seconds);
  }
  return sum;
}

double BatchEfficiency(const ThroughputResult& batch, const ThroughputResult& raw,
                       int num_threads) {
  return batch.env_steps_per_s / (num_threads * raw.env_steps_per_s);
}

}  // namespace apb::sim
