// Meta-training and adaptation: the frozen backbone never moves, per-task state stays per task.
#include "rl/adaptation.h"

#include <gtest/gtest.h>

#include "rl/policy_file.h"
#include "rl/task_slices.h"
#include "rl/algos/td3_learner.h"
#include "td3_run.h"

namespace apb::rl {
namespace {

// The values of task `task`'s share of a group (the whole group with num_tasks 1).
std::vector<float> SliceValues(const nn::ApbPolicy& p, int group, int num_tasks, int task) {
  std::vector<float> out;
  for (const SliceRange& s : TaskSlices(p.params(), group, num_tasks, task))
    out.insert(out.end(), p.params().values().begin() + s.offset,
               p.params().values().begin() + s.offset + s.size);
  return out;
}
std::vector<float> GroupValues(const nn::ApbPolicy& p, int group) {
  return SliceValues(p, group, 1, 0);
}
std::vector<float> TaskValues(const nn::ApbPolicy& p, int group, int task) {
  return SliceValues(p, group, p.config().num_tasks, task);
}

Td3RunConfig Small(std::vector<double> params, bool shared) {
  Td3RunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = std::move(params);
  r.loop.steps = 600;
  r.loop.start_steps = 100;
  r.loop.eval_every = 300;
  r.loop.eval_episodes = 1;
  r.loop.buffer_size = 2000;
  r.learner.td3.hidden = {32, 32};
  r.learner.td3.batch_size = 32;
  r.learner.td3.shared_backbone = shared;
  return r;
}

TEST(AdaptationTest, MetaBackboneIsLoadedAndStaysBitIdentical) {
  const Td3Run meta(Small({0.3, 1.2, 2.5}, true));
  meta.loop->Run(nullptr);
  const std::string path = testing::TempDir() + "/meta_backbone.h5";
  const nn::ApbPolicy& meta_actor = meta.td3().actor();
  SavePolicy(path, meta_actor, {meta_actor.config(), "point-reach", {0.3, 1.2, 2.5}});
  const std::vector<float> backbone = GroupValues(meta_actor, meta_actor.backbone_group());

  Td3RunConfig a = Small({4.7}, false);
  a.loop.block_episodes = 2;
  a.loop.block_updates = 50;
  a.loop.start_steps = 0;
  a.learner.explore = "param";
  a.learner.reset.every_episodes = 4;
  a.learner.reset.init_scale = 0.01;
  const Td3Run adapt(a);
  adapt.PrepareActor([&](nn::ApbPolicy& actor) {
    PrepareAdaptationActor(AdaptMode::kMetaBackbone, path, 0.01, 7, actor);
  });
  nn::ApbPolicy& actor = adapt.td3().actor();
  EXPECT_EQ(GroupValues(actor, actor.backbone_group()), backbone);
  const std::vector<float> adapters0 = GroupValues(actor, actor.adapter_group());
  adapt.loop->Run(nullptr);
  EXPECT_EQ(GroupValues(actor, actor.backbone_group()), backbone);           // frozen
  EXPECT_EQ(GroupValues(adapt.td3().actor_target(), actor.backbone_group()), backbone);
  EXPECT_NE(GroupValues(actor, actor.adapter_group()), adapters0);           // g, h trained
  EXPECT_GT(adapt.td3().num_updates(), 0);
}

TEST(AdaptationTest, EverySeedGetsTheMetaBackbone) {
  const Td3Run meta(Small({0.3, 1.2}, true));
  const std::string path = testing::TempDir() + "/meta_backbone_seeds.h5";
  const nn::ApbPolicy& meta_actor = meta.td3().actor();
  SavePolicy(path, meta_actor, {meta_actor.config(), "point-reach", {0.3, 1.2}});
  const Td3Run adapt(Small({4.7, 4.7, 4.7}, false));  // three independent seeds
  adapt.PrepareActor([&](nn::ApbPolicy& actor) {
    PrepareAdaptationActor(AdaptMode::kMetaBackbone, path, 0.01, 7, actor);
  });
  nn::Mlp& f = adapt.td3().actor().f();
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < f.num_layers(); ++l) {
      const nn::StackedAffine& want = meta.td3().actor().f().layer(l);
      EXPECT_TRUE(std::equal(want.Weight(0), want.Weight(0) + want.in_dim() * want.out_dim(),
                             f.layer(l).Weight(k))) << "seed " << k << " layer " << l;
    }
}

TEST(AdaptationTest, RandomBackboneStaysFrozenAndScratchTrainsEverything) {
  for (AdaptMode mode : {AdaptMode::kRandomBackbone, AdaptMode::kScratch}) {
    Td3RunConfig a = Small({4.7}, false);
    const Td3Run t(a);
    t.PrepareActor([&](nn::ApbPolicy& actor) { PrepareAdaptationActor(mode, "", 0.01, 3, actor); });
    nn::ApbPolicy& actor = t.td3().actor();
    const std::vector<float> before = GroupValues(actor, actor.backbone_group());
    t.loop->Run(nullptr);
    const bool moved = GroupValues(actor, actor.backbone_group()) != before;
    EXPECT_EQ(moved, mode == AdaptMode::kScratch);
  }
}

// Lockstep seeds are independent learners: seed 0 of a three-seed adaptation (parameter noise,
// blocks, adapter resets) learns exactly what it learns alone. Its adapter resets restart only
// its own Adam state (per-task step counts), whatever the other seeds do.
TEST(AdaptationTest, ASeedLearnsTheSameAloneAndAmongOthers) {
  auto run = [](std::vector<double> params) {
    Td3RunConfig a = Small(std::move(params), false);
    a.loop.block_episodes = 2;
    a.loop.block_updates = 30;
    a.loop.start_steps = 0;
    a.learner.explore = "param";
    a.learner.param_noise.sigma = 0.01;
    a.learner.reset.every_episodes = 3;
    a.learner.reset.init_scale = 0.01;
    const Td3Run t(a);
    t.PrepareActor([&](nn::ApbPolicy& actor) {
      PrepareAdaptationActor(AdaptMode::kRandomBackbone, "", 0.01, 7, actor);
    });
    t.loop->Run(nullptr);
    std::vector<double> curve;
    for (const EvalPoint& p : t.loop->curve()) curve.push_back(p.returns[0]);
    nn::ApbPolicy& actor = t.td3().actor();
    return std::make_pair(curve, TaskValues(actor, actor.adapter_group(), 0));
  };
  EXPECT_EQ(run({4.7}), run({4.7, 4.7, 4.7}));
}

// After a block's updates the next episode acts with the updated actor: with σ = 0 the acting
// copy equals the actor once the last block of the run has ended.
TEST(AdaptationTest, EpisodesAfterABlockActWithItsUpdates) {
  Td3RunConfig a = Small({4.7, 1.0}, false);
  a.loop.steps = 400;  // two blocks of two 50-step episodes... and one more
  a.loop.block_episodes = 2;
  a.loop.block_updates = 20;
  a.loop.start_steps = 0;
  a.learner.explore = "param";
  a.learner.param_noise.sigma = 0.0;
  const Td3Run t(a);
  t.loop->Run(nullptr);
  const auto actor = t.td3().actor().params().values();
  const auto acting = t.learner().acting_policy()->params().values();
  EXPECT_TRUE(std::equal(actor.begin(), actor.end(), acting.begin()));
  EXPECT_GT(t.td3().num_updates(), 0);
}

TEST(AdaptationTest, MissingBackboneFileIsAClearError) {
  const Td3Run t(Small({4.7}, false));
  EXPECT_THROW(t.PrepareActor([](nn::ApbPolicy& actor) {
    PrepareAdaptationActor(AdaptMode::kMetaBackbone, "/no/backbone.h5", 0.01, 1, actor);
  }), Error);
}

// One update of meta-training: task 1's data reach the shared backbone, but no other task's
// critic or adapters.
TEST(MetaTrainingTest, PerTaskStateStaysPerTask) {
  auto one_update = [](bool change_task1) {
    Td3Config c;
    c.num_tasks = 3;
    c.obs_dim = 4;
    c.act_dim = 2;
    c.hidden = {16, 16};
    c.batch_size = 8;
    c.policy_delay = 1;  // the actor step runs in the first update
    c.shared_backbone = true;
    Td3 td3(c);
    MultiTaskReplay replay(3, 100, 4, 2);
    Rng rng(2);
    for (int s = 0; s < 50; ++s) {
      std::vector<float> o(12), a(6), r(3), n(12);
      for (auto* v : {&o, &a, &r, &n})
        for (float& x : *v) x = static_cast<float>(rng.Uniform(-1, 1));
      const std::vector<uint8_t> no(3, 0);
      replay.AddRows(o, a, r, n, no, no);
    }
    if (change_task1) {
      ReplayBuffer& b = replay.mutable_task(1);
      for (int s = 0; s < 50; ++s) {
        const float o[4] = {9, 9, 9, 9}, a[2] = {1, -1}, n[4] = {-9, 9, -9, 9};
        b.Add(o, a, 5.0f, n, false, false);
      }
    }
    td3.Update(replay);
    return std::make_pair(std::vector<float>(td3.actor().params().values().begin(),
                                             td3.actor().params().values().end()),
                          std::vector<float>(td3.critic().params().values().begin(),
                                             td3.critic().params().values().end()));
  };
  const auto base = one_update(false), changed = one_update(true);
  nn::ApbPolicyConfig pc;
  pc.num_tasks = 3;
  pc.obs_dim = 4;
  pc.act_dim = 2;
  pc.hidden = {16, 16};
  nn::ApbPolicy probe(pc);
  nn::TwinCriticConfig qc;
  qc.num_tasks = 3;
  qc.obs_dim = 4;
  qc.act_dim = 2;
  qc.hidden = {16, 16};
  nn::TwinCritic qprobe(qc);
  auto slice_equal = [](const std::vector<float>& x, const std::vector<float>& y,
                        const std::vector<SliceRange>& slices) {
    for (const SliceRange& s : slices)
      for (int64_t i = s.offset; i < s.offset + s.size; ++i)
        if (x[i] != y[i]) return false;
    return true;
  };
  for (int k : {0, 2}) {
    EXPECT_TRUE(slice_equal(base.first, changed.first,
                            TaskSlices(probe.params(), probe.adapter_group(), 3, k))) << k;
    EXPECT_TRUE(slice_equal(base.second, changed.second,
                            TaskSlices(qprobe.params(), qprobe.group(), 3, k))) << k;
  }
  EXPECT_FALSE(slice_equal(base.first, changed.first,
                           TaskSlices(probe.params(), probe.adapter_group(), 3, 1)));
  EXPECT_FALSE(slice_equal(base.first, changed.first,
                           TaskSlices(probe.params(), probe.backbone_group(), 1, 0)));
}

}  // namespace
}  // namespace apb::rl
