#include "nn/sgd.h"

#include <gtest/gtest.h>

#include <vector>

#include "common/error.h"

namespace apb::nn {
namespace {

TEST(Sgd, FlatStepMatchesHandComputation) {
  std::vector<float> w = {1.0f, -2.0f, 0.5f}, g = {0.25f, -1.0f, 4.0f};
  SgdStep(0.5f, g, w);
  EXPECT_EQ(w, (std::vector<float>{0.875f, -1.5f, -1.5f}));
  std::vector<float> short_g(2);
  EXPECT_THROW(SgdStep(0.1f, short_g, w), Error);
}

TEST(Sgd, ParamSetStepSkipsFrozenGroups) {
  ParamSet p;
  const int a = p.AddGroup("a"), b = p.AddGroup("b");
  const int ta = p.AddTensor("ta", {2}, a), tb = p.AddTensor("tb", {2}, b);
  p.Allocate();
  for (float& g : p.grads()) g = 2.0f;
  p.Value(ta)[0] = 1.0f;
  p.Value(tb)[0] = 1.0f;
  p.SetFrozen(b, true);
  SgdStep(0.25f, p);
  EXPECT_EQ(p.Value(ta)[0], 0.5f);
  EXPECT_EQ(p.Value(ta)[1], -0.5f);
  EXPECT_EQ(p.Value(tb)[0], 1.0f);
  EXPECT_EQ(p.Value(tb)[1], 0.0f);
}

}  // namespace
}  // namespace apb::nn
