#include "rl/collect.h"

#include <algorithm>
#include <exception>
#include <filesystem>
#include <set>

#include "common/error.h"
#include "common/file_checks.h"
#include "sim/batch_sim.h"

namespace apb::rl {
namespace {

// Round buffers: env e's step t is row e*horizon + t.
struct RoundBuffers {
  std::vector<float> obs, next_obs;          // (num_envs*horizon x obs_dim)
  std::vector<float> action;                 // (num_envs*horizon x act_dim)
  std::vector<float> reward;                 // (num_envs*horizon)
  std::vector<uint8_t> terminal, timeout;    // (num_envs*horizon)
  std::vector<int> length;                   // (num_envs) steps of this round's episode
  std::vector<double> ret;                   // (num_envs) its undiscounted return
  RoundBuffers(int n, int h, int ds, int da)
      : obs(size_t(n) * h * ds), next_obs(size_t(n) * h * ds), action(size_t(n) * h * da),
        reward(size_t(n) * h), terminal(size_t(n) * h), timeout(size_t(n) * h), length(n),
        ret(n) {}
};

// One episode per environment (all start together), at most `h` steps each.
void RunRound(CollectActor& actor, int h, sim::BatchSim& sim, std::span<Rng> rngs,
              nn::RowMatrix& actions, RoundBuffers& b) {
  const int n = sim.num_envs(), ds = sim.obs_dim(), da = sim.act_dim();
  std::fill(b.length.begin(), b.length.end(), 0);
  std::fill(b.ret.begin(), b.ret.end(), 0.0);
  sim.Reset();
  int active = n;
  for (int t = 0; t < h && active > 0; ++t) {
    for (int e = 0; e < n; ++e)
      if (b.length[e] == t)
        std::copy_n(sim.obs().data() + size_t(e) * ds, ds, b.obs.data() + (size_t(e) * h + t) * ds);
    actor.Act({sim.obs().data(), n, ds}, rngs, nn::View(actions));
    const nn::ConstMatrixView a = nn::View(actions);
    sim.Step({a.data, size_t(n) * da}, n, da);
    for (int e = 0; e < n; ++e) {
      if (b.length[e] != t) continue;  // its episode already ended this round
      const size_t row = size_t(e) * h + t;
      const bool term = sim.terminated()[e], trunc = sim.truncated()[e];
      const float* next = ((term || trunc) ? sim.final_obs() : sim.obs()).data() + size_t(e) * ds;
      std::copy_n(next, ds, b.next_obs.data() + row * ds);
      std::copy_n(a.Row(e), da, b.action.data() + row * da);
      b.reward[row] = sim.rewards()[e];
      b.terminal[row] = term;
      b.timeout[row] = !term && (trunc || t == h - 1);
      b.ret[e] += sim.rewards()[e];
      b.length[e] = t + 1;
      if (term || b.timeout[row]) --active;
    }
  }
}

}  // namespace

void CollectConfig::Validate() const {
  if (transitions < 1 || transitions > kMaxCollectTransitions)
    throw Error("collect: --transitions must be in 1.." + std::to_string(kMaxCollectTransitions));
  if (horizon < 0) throw Error("collect: --horizon must be >= 1 (0: the family's)");
  if (num_envs < 1 || num_envs > kMaxCollectEnvs)
    throw Error("collect: --envs must be in 1.." + std::to_string(kMaxCollectEnvs));
  if (num_threads < 0) throw Error("collect: --threads must be >= 0 (0: all cores)");
}

CollectStats Collect(CollectActor& actor, const CollectConfig& config,
                     storage::DatasetWriter* out) {
  config.Validate();
  sim::BatchSimConfig sc;
  sc.family = config.family;
  sc.params.assign(config.num_envs, config.param);
  sc.seed = config.seed;
  sc.num_threads = config.num_threads;
  sc.options.never_terminate = config.never_terminate;
  sim::BatchSim sim(sc);
  const int h = config.horizon == 0 ? sim.horizon() : config.horizon;
  if (h > sim.horizon())
    throw Error("collect: --horizon " + std::to_string(h) + " exceeds the family's " +
                std::to_string(sim.horizon()));
  const int n = sim.num_envs(), ds = sim.obs_dim(), da = sim.act_dim();
  if (actor.obs_dim() != ds || actor.act_dim() != da)
    throw Error("collect: the policy's obs/act dims do not match family " + config.family);
  if (out->info().obs_dim != ds || out->info().act_dim != da)
    throw Error("collect: the dataset's obs/act dims do not match family " + config.family);
  RoundBuffers b(n, h, ds, da);
  nn::RowMatrix actions(n, da);  // (num_envs x act_dim)
  std::vector<Rng> rngs;
  for (int e = 0; e < n; ++e) rngs.emplace_back(config.seed, kCollectActionStream + e);
  CollectStats stats;
  double return_sum = 0.0;
  int64_t left = config.transitions;
  while (left > 0) {
    RunRound(actor, h, sim, rngs, actions, b);
    for (int e = 0; e < n && left > 0; ++e) {
      const int64_t rows = std::min<int64_t>(b.length[e], left);
      const size_t r0 = size_t(e) * h, last = r0 + rows - 1;
      if (rows == b.length[e]) {
        const bool first = stats.complete_episodes++ == 0;
        stats.min_return = first ? b.ret[e] : std::min(stats.min_return, b.ret[e]);
        stats.max_return = first ? b.ret[e] : std::max(stats.max_return, b.ret[e]);
        return_sum += b.ret[e];
      } else if (!b.terminal[last]) {
        b.timeout[last] = 1;  // cut by the budget
      }
      out->Add({b.obs.data() + r0 * ds, size_t(rows) * ds},
               {b.action.data() + r0 * da, size_t(rows) * da}, {b.reward.data() + r0, size_t(rows)},
               {b.next_obs.data() + r0 * ds, size_t(rows) * ds},
               {b.terminal.data() + r0, size_t(rows)}, {b.timeout.data() + r0, size_t(rows)}, rows);
      ++stats.episodes;
      left -= rows;
    }
  }
  stats.mean_return = stats.complete_episodes ? return_sum / stats.complete_episodes : 0.0;
  return stats;
}

std::unique_ptr<nn::ApbPolicy> ExtractTask(const nn::ApbPolicy& policy, int task) {
  const int num_tasks = policy.config().num_tasks;
  if (task < 0 || task >= num_tasks)
    throw Error("collect: --learner " + std::to_string(task) + " out of range (the policy has " +
                std::to_string(num_tasks) + " tasks)");
  nn::ApbPolicyConfig c = policy.config();
  c.num_tasks = 1;
  c.shared_backbone = true;
  auto one = std::make_unique<nn::ApbPolicy>(c);
  CopyTaskBlock(policy.params(), task, num_tasks, &one->params());
  return one;
}

std::string LearnerDatasetPath(const std::string& path, int learner, int num_learners) {
  if (num_learners == 1) return path;
  const std::filesystem::path p(path);
  return (p.parent_path() / (p.stem().string() + "-learner" + std::to_string(learner) +
                             p.extension().string()))
      .string();
}

TransitionDumper::TransitionDumper(const std::string& path, const std::string& family,
                                   const std::vector<double>& params, uint64_t seed,
                                   int obs_dim, int act_dim, int horizon,
                                   const storage::DatasetOptions& options) {
  const int k = static_cast<int>(params.size());
  for (int i = 0; i < k; ++i) {
    storage::DatasetInfo info{family, params[i], seed, "td3-training learner " + std::to_string(i),
                              horizon, APB_VERSION, obs_dim, act_dim};
    writers_.push_back(storage::DatasetWriter::Create(LearnerDatasetPath(path, i, k), info, options));
  }
}

void TransitionDumper::Add(const TransitionRows& r) {
  APB_CHECK(r.num_envs == static_cast<int>(writers_.size()));
  const size_t ds = r.obs_dim, da = r.act_dim;
  for (size_t k = 0; k < writers_.size(); ++k)
    writers_[k]->Add(r.obs.subspan(k * ds, ds), r.action.subspan(k * da, da),
                     r.reward.subspan(k, 1), r.next_obs.subspan(k * ds, ds),
                     r.terminated.subspan(k, 1), r.truncated.subspan(k, 1), 1);
}

void TransitionDumper::Close() {
  // every file is closed (or its partial file removed) even when an earlier one fails; the
  // disk writes of all files are started before the first sync waits, so the syncs overlap
  std::exception_ptr first;
  auto each = [&](auto&& step) {
    for (auto& w : writers_) {
      try {
        step(*w);
      } catch (...) {
        if (!first) first = std::current_exception();
      }
    }
  };
  each([](storage::DatasetWriter& w) { w.Seal(); });
  if (!first) each([](storage::DatasetWriter& w) { StartWriteback(w.partial_path()); });
  if (!first) each([](storage::DatasetWriter& w) { w.Commit(); });
  if (first) std::rethrow_exception(first);
  std::set<std::filesystem::path> synced;  // one directory sync per directory, not per file
  for (auto& w : writers_)
    if (synced.insert(std::filesystem::path(w->path()).parent_path()).second)
      SyncParentDirectory(w->path());
}

}  // namespace apb::rl
