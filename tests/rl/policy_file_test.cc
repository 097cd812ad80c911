// Policy files: the rebuilt policy acts bit-identically; bad files name the file.
#include "rl/policy_file.h"

#include <cstdio>
#include <cstring>

#include <gtest/gtest.h>

#include "common/error.h"
#include "storage/hdf5.h"

namespace apb::rl {
namespace {

TEST(PolicyFileTest, RoundTripActsIdentically) {
  nn::ApbPolicyConfig c;
  c.num_tasks = 2;
  c.obs_dim = 5;
  c.act_dim = 2;
  c.hidden = {16, 8};
  c.shared_backbone = false;
  nn::ApbPolicy pi(c);
  Rng rng(1);
  pi.InitBackboneFanIn(rng);
  for (int k = 0; k < 2; ++k) pi.InitAdaptersFanIn(k, rng);
  const std::string path = testing::TempDir() + "/policy_roundtrip.h5";
  SavePolicy(path, pi, {c, "point-reach", {0.25, 1.5}});
  LoadedPolicy back = LoadPolicy(path);
  EXPECT_EQ(back.info.family, "point-reach");
  EXPECT_EQ(back.info.params, (std::vector<double>{0.25, 1.5}));
  EXPECT_EQ(back.info.config.hidden, c.hidden);
  EXPECT_FALSE(back.info.config.shared_backbone);
  nn::RowMatrix obs = nn::RowMatrix::Random(6, 5);
  nn::ApbPolicyCache a = pi.MakeCache(6), b = back.policy->MakeCache(6);
  pi.Forward(nn::View(obs), 3, a);
  back.policy->Forward(nn::View(obs), 3, b);
  EXPECT_EQ(0, std::memcmp(pi.Action(a, 6).data, back.policy->Action(b, 6).data, 6 * 2 * 4));
}

TEST(PolicyFileTest, MissingOrForeignFilesAreRejectedByName) {
  EXPECT_THROW(LoadPolicy("/no/such/policy.h5"), Error);
  const std::string path = testing::TempDir() + "/not_a_policy.h5";
  FILE* f = std::fopen(path.c_str(), "w");
  std::fputs("hello", f);
  std::fclose(f);
  try {
    LoadPolicy(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

// Sizes in a policy file are checked before a policy of that size is allocated (issue 18,
// defect 7): widths beyond the limits, more parameters than the file can hold, a task count
// that does not match the task parameters.
TEST(PolicyFileTest, SizesFromTheFileAreCheckedBeforeAllocating) {
  nn::ApbPolicyConfig c;
  c.obs_dim = 5;
  c.act_dim = 2;
  c.hidden = {16};
  nn::ApbPolicy pi(c);
  const std::string path = testing::TempDir() + "/policy_sizes.h5";
  auto expect = [&](const char* attr, const std::string& value, const std::string& message) {
    SavePolicy(path, pi, {c, "point-reach", {0.25}});
    {
      h5::File f = h5::File::OpenReadWrite(path);
      H5Adelete(f.id(), attr);
      if (std::string(attr) == "policy_hidden" || std::string(attr) == "task_params")
        f.WriteAttribute("/", attr, value);
      else
        f.WriteAttribute("/", attr, static_cast<int64_t>(std::stoll(value)));
      f.Close();
    }
    try {
      LoadPolicy(path);
      ADD_FAILURE() << attr << " = " << value;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  };
  expect("policy_hidden", "100000,100000", "'policy_hidden' = 100000 is outside");
  expect("policy_hidden", "4000,4000", "more than the file's");  // 16M parameters, 8 kB file
  expect("policy_obs_dim", "1099511627776", "'policy_obs_dim'");
  expect("policy_num_tasks", "3", "'task_params' has 1 values for 3 tasks");
  expect("task_params", "nan", "not a list of numbers");
  expect("policy_hidden", "16abc", "not a list of numbers");
}

}  // namespace
}  // namespace apb::rl

namespace apb::rl {
namespace {

nn::ApbPolicyConfig Independent(int tasks, std::vector<int64_t> hidden) {
  nn::ApbPolicyConfig c;
  c.num_tasks = tasks;
  c.obs_dim = 5;
  c.act_dim = 2;
  c.hidden = std::move(hidden);
  c.shared_backbone = false;
  return c;
}

TEST(PolicyFileTest, LoadBackboneIntoTakesTheChosenLearnersBackbone) {
  nn::ApbPolicy two(Independent(2, {8}));
  Rng rng(3);
  two.InitBackboneFanIn(rng);  // a different backbone per learner
  const std::string path = testing::TempDir() + "/two_learners.h5";
  SavePolicy(path, two, {two.config(), "point-reach", {0.1, 0.2}});
  nn::ApbPolicyConfig one_cfg = Independent(1, {8});
  nn::ApbPolicy one(one_cfg);
  LoadBackboneInto(path, 1, &one);
  for (int l = 0; l < one.f().num_layers(); ++l) {
    const nn::StackedAffine& want = two.f().layer(l);
    EXPECT_TRUE(std::equal(want.Weight(1), want.Weight(1) + want.in_dim() * want.out_dim(),
                           one.f().layer(l).Weight(0))) << l;
    EXPECT_FALSE(std::equal(want.Weight(0), want.Weight(0) + want.in_dim() * want.out_dim(),
                            one.f().layer(l).Weight(0))) << l;
  }
  EXPECT_THROW(LoadBackboneInto(path, 2, &one), Error);  // no such learner
  nn::ApbPolicy wide(Independent(1, {16}));
  EXPECT_THROW(LoadBackboneInto(path, 0, &wide), Error);  // widths differ
}

}  // namespace
}  // namespace apb::rl
