#include "nn/embedding.h"

#include <gtest/gtest.h>

#include <vector>

#include "test_util.h"

namespace apb::nn {
namespace {

TEST(Embedding, AddsTableRowsAndScatterAddsGradients) {
  ParamSet params;
  Embedding emb(params, "t", 4, 2, params.AddGroup("g"));
  params.Allocate();
  const float table[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  std::copy_n(table, 8, emb.Table());
  const std::vector<int32_t> idx = {2, 0, 2};
  RowMatrix y(3, 2);
  y << 10, 20, 30, 40, 50, 60;
  emb.AddForward(idx, View(y));
  RowMatrix want(3, 2);
  want << 15, 26, 31, 42, 55, 66;
  testing::ExpectNear(View(y), View(want), 0, "y");
  RowMatrix dy(3, 2);
  dy << 1, 2, 3, 4, 5, 6;
  emb.Backward(idx, View(dy));
  // row 0 gets dy[1]; row 2 gets dy[0] + dy[2]; rows 1 and 3 nothing
  const float grad[8] = {3, 4, 0, 0, 6, 8, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(params.grads()[i], grad[i]) << i;
}

TEST(Embedding, BackwardMatchesFiniteDifferences) {
  ParamSet params;
  Embedding emb(params, "t", 6, 5, params.AddGroup("g"));
  params.Allocate();
  Rng rng(3);
  emb.InitNormal(1.0f, rng);
  const std::vector<int32_t> idx = {5, 1, 1, 3, 5, 5, 0};
  RowMatrix base = testing::RandomMatrix(7, 5, rng), c = testing::RandomMatrix(7, 5, rng);
  RowMatrix y(7, 5);
  auto loss = [&] {
    y = base;
    emb.AddForward(idx, View(y));
    return testing::Dot(View(y), c);
  };
  emb.Backward(idx, View(c));
  testing::ExpectGradient(params.values(), params.grads(), loss, {}, "table");
}

TEST(Embedding, RejectsIndexOutOfRangeNamingIt) {
  ParamSet params;
  Embedding emb(params, "timestep", 3, 2, params.AddGroup("g"));
  params.Allocate();
  RowMatrix y = RowMatrix::Zero(2, 2);
  const std::vector<int32_t> idx = {0, 3};
  try {
    emb.AddForward(idx, View(y));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'timestep' index 3 at row 1"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(y(0, 0), 0.0f);  // nothing written before the check
}

}  // namespace
}  // namespace apb::nn
