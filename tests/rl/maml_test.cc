// The MAML family on the on-policy loop (point-reach, tiny sizes): what each variant's inner
// loop adapts, the same bits on 1 and 2 threads, a checkpoint that resumes bit-identically,
// the OOD test protocol's axis, and VPG still on the one-rollout path.
#include "rl/algos/maml.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/expect_error.h"
#include "rl/algos/maml_adapt.h"

namespace apb::rl {
namespace {

MamlRunConfig Tiny(const std::string& variant, int threads, int iterations = 3) {
  MamlRunConfig r;
  r.loop.family = "point-reach";
  r.loop.params = {0.5, 1.5, 2.5};  // three tasks per meta-batch
  r.loop.envs_per_learner = 4;
  r.loop.rollout_steps = 50;        // one whole episode per rollout
  r.loop.resample_tasks = true;
  r.loop.never_terminate = true;
  r.loop.steps = 2 * 50 * iterations;
  r.loop.eval_every = 100;
  r.loop.eval_episodes = 2;
  r.loop.seed = 5;
  r.loop.num_threads = threads;
  r.learner.variant = variant;
  r.learner.hidden = {16, 16};
  r.learner.context_dim = 3;
  r.test.steps = 2;
  r.test.trajectories = 3;
  return r;
}

std::vector<float> Copy(std::span<const float> x) { return {x.begin(), x.end()}; }

// One meta-iteration: θ'_k - θ0 is nonzero only where the variant's inner mask is.
void ExpectAdaptsOnly(const std::string& variant, std::initializer_list<PolicyPart> parts,
                      bool anil_log_std = true) {
  MamlRunConfig c = Tiny(variant, 1, 1);
  c.learner.anil_log_std = anil_log_std;
  const auto loop = MakeMamlLoop(c);
  MamlLearner& l = loop->learner_as<MamlLearner>();
  const std::vector<float> theta0 = Copy(l.theta());
  loop->Run(nullptr);
  const std::vector<float> mask = l.policy().Mask(parts);
  for (int k = 0; k < 3; ++k) {
    const auto x = l.adapted(k);
    int changed = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      if (mask[i] == 0.0f) {
        ASSERT_EQ(x[i], theta0[i]) << variant << " task " << k << " entry " << i;
      } else {
        changed += x[i] != theta0[i];
      }
    }
    EXPECT_GT(changed, 0) << variant << " task " << k;
  }
  // the outer step moved θ, and never φ
  const std::vector<float> ctx = l.policy().Mask({PolicyPart::kContext});
  int moved = 0;
  for (size_t i = 0; i < theta0.size(); ++i) {
    if (ctx[i] != 0.0f) {
      EXPECT_EQ(l.theta()[i], 0.0f);
    }
    moved += l.theta()[i] != theta0[i];
  }
  EXPECT_GT(moved, 0) << variant << ": the TRPO step was never accepted";
  ASSERT_EQ(l.history().size(), 1u);
  EXPECT_LT(l.history()[0].kl, c.learner.trpo.max_kl);
}

TEST(MamlTest, MamlAdaptsEveryPolicyParameter) {
  ExpectAdaptsOnly("maml", {PolicyPart::kBody, PolicyPart::kHead, PolicyPart::kLogStd});
}
TEST(MamlTest, AnilAdaptsOnlyTheHead) {
  ExpectAdaptsOnly("anil", {PolicyPart::kHead, PolicyPart::kLogStd});
  ExpectAdaptsOnly("anil", {PolicyPart::kHead}, /*anil_log_std=*/false);
}
TEST(MamlTest, CaviaAdaptsOnlyTheContext) { ExpectAdaptsOnly("cavia", {PolicyPart::kContext}); }

TEST(MamlTest, SameSeedSameBitsOnAnyThreadCount) {
  for (const char* variant : {"maml", "cavia"}) {
    const auto a = MakeMamlLoop(Tiny(variant, 1)), b = MakeMamlLoop(Tiny(variant, 2));
    a->Run(nullptr);
    b->Run(nullptr);
    ASSERT_EQ(a->curve().size(), b->curve().size());
    ASSERT_EQ(a->curve().size(), 4u);  // steps 0, 100, 200, 300
    for (size_t i = 0; i < a->curve().size(); ++i)
      EXPECT_EQ(a->curve()[i].returns, b->curve()[i].returns) << variant << " " << i;
    const auto& ha = a->learner_as<MamlLearner>().history();
    const auto& hb = b->learner_as<MamlLearner>().history();
    ASSERT_EQ(ha.size(), 3u);
    for (size_t i = 0; i < ha.size(); ++i) {
      EXPECT_EQ(ha[i].pre_return, hb[i].pre_return);
      EXPECT_EQ(ha[i].post_return, hb[i].post_return);
      EXPECT_EQ(ha[i].kl, hb[i].kl);
    }
    EXPECT_EQ(Copy(a->learner_as<MamlLearner>().theta()),
              Copy(b->learner_as<MamlLearner>().theta()));
  }
}

struct Killed {};

TEST(MamlTest, CheckpointResumesBitIdentically) {
  const MamlRunConfig r = Tiny("maml", 2, 4);
  const std::string path = ::testing::TempDir() + "/maml_checkpoint.h5";
  const RunDescription run{"maml", "maml"};
  {
    const auto doomed = MakeMamlLoop(r);
    doomed->set_checkpoint_hook(200, [&] { doomed->SaveCheckpoint(path, run); });
    EXPECT_THROW(doomed->Run([](const RunProgress& p) { if (p.step >= 300) throw Killed{}; },
                             {}, 0.0),
                 Killed);
  }
  const auto resumed = MakeMamlLoop(r);
  resumed->LoadCheckpoint(path, run);
  EXPECT_EQ(resumed->step(), 200);
  resumed->Run(nullptr);
  const auto full = MakeMamlLoop(r);
  full->Run(nullptr);
  ASSERT_EQ(resumed->curve().size(), full->curve().size());
  for (size_t i = 0; i < full->curve().size(); ++i)
    EXPECT_EQ(resumed->curve()[i].returns, full->curve()[i].returns) << i;
  const auto& hr = resumed->learner_as<MamlLearner>().history();
  const auto& hf = full->learner_as<MamlLearner>().history();
  ASSERT_EQ(hr.size(), hf.size());
  for (size_t i = 0; i < hf.size(); ++i) EXPECT_EQ(hr[i].post_return, hf[i].post_return) << i;
  EXPECT_EQ(Copy(resumed->learner_as<MamlLearner>().theta()),
            Copy(full->learner_as<MamlLearner>().theta()));
  std::filesystem::remove(path);
}

TEST(MamlTest, BadBudgetsAreRefused) {
  MamlRunConfig r = Tiny("maml", 1);
  r.loop.steps = 150;
  testing::ExpectErrorMentions([&] { MakeMamlLoop(r); }, "multiple of 2 x rollout_steps");
  r = Tiny("maml", 1);
  r.loop.reset_each_iteration = false;
  testing::ExpectErrorMentions([&] { MakeMamlLoop(r); }, "reset_each_iteration");
}

TEST(MamlTest, AdaptationCurveIsOnTheTaskStepAxis) {
  const MamlRunConfig r = Tiny("anil", 2, 1);
  const auto loop = MakeMamlLoop(r);
  loop->Run(nullptr);
  const auto theta = loop->learner_as<MamlLearner>().theta();
  const auto a = AdaptOnTask(r, theta, 4.0, 9), b = AdaptOnTask(r, theta, 4.0, 9);
  ASSERT_EQ(a.size(), 3u);  // before any step, after 1, after 2
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].env_steps, static_cast<int64_t>(k) * 3 * 50);
    EXPECT_EQ(a[k].mean_return, b[k].mean_return);
    EXPECT_LT(a[k].mean_return, 0.0);  // point-reach rewards are negative distances
  }
  EXPECT_NE(a[0].mean_return, a[2].mean_return);
}

}  // namespace
}  // namespace apb::rl
