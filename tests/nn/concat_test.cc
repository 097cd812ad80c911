#include "nn/concat.h"

#include <gtest/gtest.h>

#include <vector>

#include "nn/mlp.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

TEST(Concat, ConcatAndSplitMatchHandLayout) {
  Rng rng(101);
  RowMatrix s = RandomMatrix(3, 2, rng), a = RandomMatrix(3, 1, rng), z = RandomMatrix(3, 3, rng);
  RowMatrix x(3, 6);
  ConcatColumns({View(s), View(a), View(z)}, View(x));
  for (int64_t r = 0; r < 3; ++r) {
    EXPECT_EQ(x(r, 0), s(r, 0));
    EXPECT_EQ(x(r, 1), s(r, 1));
    EXPECT_EQ(x(r, 2), a(r, 0));
    for (int j = 0; j < 3; ++j) EXPECT_EQ(x(r, 3 + j), z(r, j));
  }
  RowMatrix ds(3, 2), dz = RowMatrix::Ones(3, 3);
  SplitColumns(View(x), {View(ds), MatrixView{nullptr, 3, 1}, View(dz)});  // a's gradient unwanted
  EXPECT_TRUE(ds == s);
  EXPECT_TRUE(dz == z);
  AddSplitColumns(View(x), {MatrixView{nullptr, 3, 2}, MatrixView{nullptr, 3, 1}, View(dz)});
  EXPECT_TRUE(dz == RowMatrix(2 * z));
}

// PEARL's Q(s, a, z): an Mlp over [s | a | z]; the per-view gradients are the column blocks of
// the full input gradient, and d/dz matches finite differences in z.
TEST(Concat, PerViewGradientsOfAnMlpOverSeveralViews) {
  const int64_t rows = 5, ds = 3, da = 2, dz = 4;
  ParamSet p;
  Mlp q(p, "q", 1, {ds + da + dz, 12, 1}, Activation::kTanh, Activation::kNone, p.AddGroup("q"));
  p.Allocate();
  Rng rng(102);
  q.InitFanInUniform(0, rng);
  RowMatrix s = RandomMatrix(rows, ds, rng), a = RandomMatrix(rows, da, rng);
  RowMatrix z = RandomMatrix(rows, dz, rng), c = RandomMatrix(rows, 1, rng);
  RowMatrix x(rows, ds + da + dz), d_x(rows, ds + da + dz);
  MlpCache cache = q.MakeCache(rows);
  auto loss = [&] {
    ConcatColumns({View(s), View(a), View(z)}, View(x));
    q.Forward(View(x), rows, cache);
    return testing::Dot(q.Output(cache, rows), c);
  };
  loss();
  MatrixView d_x_view = View(d_x);
  q.Backward(View(x), View(c), rows, cache, 1.0f, false, &d_x_view);
  RowMatrix d_s(rows, ds), d_a(rows, da), d_z(rows, dz);
  SplitColumns(View(d_x), {View(d_s), View(d_a), View(d_z)});
  EXPECT_TRUE(d_s == d_x.leftCols(ds));
  EXPECT_TRUE(d_a == d_x.middleCols(ds, da));
  EXPECT_TRUE(d_z == d_x.rightCols(dz));
  testing::ExpectGradient({z.data(), size_t(z.size())}, {d_z.data(), size_t(d_z.size())}, loss, {},
                          "d_z");
  testing::ExpectGradient({a.data(), size_t(a.size())}, {d_a.data(), size_t(d_a.size())}, loss, {},
                          "d_a");
}

TEST(Concat, RejectsWidthsThatDoNotAddUp) {
  RowMatrix s(3, 2), a(3, 1), wrong_rows(2, 1), x(3, 4);
  EXPECT_THROW(ConcatColumns({View(s), View(a)}, View(x)), Error);
  RowMatrix x3(3, 3);
  EXPECT_THROW(ConcatColumns({View(s), View(wrong_rows)}, View(x3)), Error);
  EXPECT_THROW(ConcatColumns({View(s), ConstMatrixView{nullptr, 3, 1}}, View(x3)), Error);
}

}  // namespace
}  // namespace apb::nn
