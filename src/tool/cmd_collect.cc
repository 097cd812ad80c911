// apb collect: rolls a trained policy (DIR/policy.h5 of `apb td3` or `apb sac`) out on the
// batched simulator and writes a transition dataset (docs/datasets.md). A SAC policy samples
// its actions (--deterministic: tanh(mean)); an APB/TD3 actor is deterministic, with optional
// Gaussian action noise (--noise). Every environment draws its actions from its own stream of
// --seed: the same file on any thread count.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>

#include "common/error.h"
#include "rl/collect.h"
#include "rl/collect_actor.h"
#include "storage/dataset.h"
#include "tool/commands.h"

namespace apb::tool {
namespace {

struct CollectFlags {
  std::string policy, family, out, compression = "none";
  bool checksum = false;
  double param = 0.0;
  rl::CollectActorOptions actor;
  rl::CollectConfig config;
};

void Run(CollectFlags& f, CLI::App* cmd) {
  f.config.Validate();  // the flags first: they cost nothing to check
  if (!(f.actor.noise >= 0.0)) throw Error("collect: --noise must be >= 0");
  rl::LoadedCollectActor loaded = rl::LoadCollectActor(f.policy, f.actor);
  rl::CollectConfig& c = f.config;
  c.family = cmd->count("--family") ? f.family : loaded.family;
  c.param = cmd->count("--param") ? f.param : loaded.param;
  c.policy_source = loaded.description;
  c.Validate();
  storage::DatasetOptions options = storage::DatasetOptions::FromLayout(
      f.compression + (f.checksum ? "+fletcher32" : ""), "--compression");
  // no chunk larger than the file: HDF5 writes a partial chunk whole
  options.append.chunk_rows = std::min<int64_t>(options.append.chunk_rows, c.transitions);
  storage::DatasetInfo info{c.family, c.param, c.seed, c.policy_source, c.horizon, APB_VERSION,
                            loaded.actor->obs_dim(), loaded.actor->act_dim()};
  auto writer = storage::DatasetWriter::Create(f.out, info, options);
  const rl::CollectStats s = rl::Collect(*loaded.actor, c, writer.get());
  writer->Close();
  std::printf("wrote %s: %lld transitions, %lld episodes, mean return %.2f over %lld complete\n",
              f.out.c_str(), static_cast<long long>(c.transitions),
              static_cast<long long>(s.episodes), s.mean_return,
              static_cast<long long>(s.complete_episodes));
}

}  // namespace

void RegisterCollect(CLI::App& app) {
  auto f = std::make_shared<CollectFlags>();
  CLI::App* cmd = app.add_subcommand("collect", "Roll a policy out and write a dataset");
  cmd->add_option("--policy", f->policy, "policy file (DIR/policy.h5 of apb td3 or apb sac)")
      ->required();
  cmd->add_option("--learner", f->actor.learner, "which learner (task) of the policy file (default 0)");
  cmd->add_flag("--deterministic", f->actor.deterministic,
                "SAC policy: act with tanh(mean) (default: sampled actions)");
  cmd->add_option("--noise", f->actor.noise,
                  "APB/TD3 actor: Gaussian action noise sigma, clipped to [-1, 1] (default 0)");
  cmd->add_option("--family", f->family, "task family (default: the policy's)");
  cmd->add_option("--param", f->param, "task parameter (default: the learner's)");
  cmd->add_option("--transitions", f->config.transitions, "transitions to write (default 100000)");
  cmd->add_option("--horizon", f->config.horizon, "episode length cap (0: the family's)");
  cmd->add_flag("--never-terminate", f->config.never_terminate,
                "episodes run to the horizon, whatever the family's termination rule");
  cmd->add_option("--envs", f->config.num_envs, "environments stepped at once (default 16)");
  cmd->add_option("--seed", f->config.seed, "environment and action-noise seed");
  cmd->add_option("--threads", f->config.num_threads, "worker threads (0: all cores)");
  cmd->add_option("--compression", f->compression, "none, gzipN or shuffle-gzipN (default none)");
  cmd->add_flag("--checksum", f->checksum,
                "also HDF5's Fletcher-32 per chunk, which h5py verifies (apb's CRC-32C of every "
                "dataset is always on; slower writes)");
  cmd->add_option("--out", f->out, "output dataset file (.h5)")->required();
  cmd->callback([f, cmd] { Run(*f, cmd); });
}

}  // namespace apb::tool
