#include "nn/affine.h"

#include <gtest/gtest.h>

#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

struct AffineFixture {
  int64_t rows = 6, in = 5, out = 4;
  Rng rng{7};
  RowMatrix x = RandomMatrix(rows, in, rng), w = RandomMatrix(out, in, rng, 0.5);
  RowMatrix b = RandomMatrix(1, out, rng), c = RandomMatrix(rows, out, rng);
  RowMatrix y{rows, out};
  double Loss() {
    AffineForward(rows, in, out, x.data(), w.data(), b.data(), y.data(), Exec::kSerial);
    return testing::Dot(View(y), c);
  }
};

TEST(Affine, ForwardMatchesNaiveOracle) {
  AffineFixture f;
  f.Loss();
  RowMatrix expect = testing::NaiveAffine(f.x, f.w.data(), f.b.data(), f.out);
  testing::ExpectNear(View(f.y), View(expect), 1e-6, "y");
}

TEST(Affine, BackwardMatchesFiniteDifferences) {
  AffineFixture f;
  RowMatrix dx(f.rows, f.in), dw = RowMatrix::Zero(f.out, f.in), db = RowMatrix::Zero(1, f.out);
  AffineBackward(f.rows, f.in, f.out, f.x.data(), f.w.data(), f.c.data(), 1.0f, dx.data(),
                 dw.data(), db.data(), Exec::kSerial);
  auto loss = [&] { return f.Loss(); };
  auto span = [](RowMatrix& m) { return std::span<float>(m.data(), m.size()); };
  testing::ExpectGradient(span(f.x), span(dx), loss, {}, "d_x");
  testing::ExpectGradient(span(f.w), span(dw), loss, {}, "d_w");
  testing::ExpectGradient(span(f.b), span(db), loss, {}, "d_b");
}

TEST(Affine, BackwardAccumulatesWeightGradsAndOverwritesInputGrads) {
  AffineFixture f;
  RowMatrix dx = RowMatrix::Constant(f.rows, f.in, 5.0f);
  RowMatrix dw = RowMatrix::Zero(f.out, f.in), db = RowMatrix::Zero(1, f.out);
  AffineBackward(f.rows, f.in, f.out, f.x.data(), f.w.data(), f.c.data(), 1.0f, dx.data(),
                 dw.data(), db.data(), Exec::kSerial);
  RowMatrix dx1 = dx, dw1 = dw, db1 = db;
  AffineBackward(f.rows, f.in, f.out, f.x.data(), f.w.data(), f.c.data(), 0.5f, dx.data(),
                 dw.data(), db.data(), Exec::kSerial);
  EXPECT_TRUE(dx.isApprox(dx1));                 // overwritten, not added
  EXPECT_TRUE(dw.isApprox(1.5f * dw1, 1e-6f));   // accumulated with scale
  EXPECT_TRUE(db.isApprox(1.5f * db1, 1e-6f));
  EXPECT_TRUE((f.c.transpose() * f.x).isApprox(dw1, 1e-5f));
}

// The bias gradient sums each column's rows in order, wherever it lies: its bits do not depend
// on the address of d_b (a task's slice of a stacked slab) or the vector width of the build.
TEST(Affine, BiasGradientBitsDoNotDependOnWhereItLies) {
  Rng rng(9);
  for (const int64_t out : {6, 17, 20, 256}) {
    const int64_t rows = 256, in = 8;
    RowMatrix x = RandomMatrix(rows, in, rng), w = RandomMatrix(out, in, rng);
    RowMatrix d_y = RandomMatrix(rows, out, rng);
    RowMatrix slab = RowMatrix::Zero(1, out + 16);
    RowMatrix first(1, out);
    for (int64_t offset = 0; offset < 16; ++offset) {
      slab.setZero();
      AffineBackward(rows, in, out, x.data(), w.data(), d_y.data(), 0.5f, nullptr, nullptr,
                     slab.data() + offset, Exec::kSerial);
      if (offset == 0) first = slab.leftCols(out);
      EXPECT_TRUE(slab.middleCols(offset, out) == first) << "out " << out << " offset " << offset;
    }
    double s0 = 0;  // and it is the sum
    for (int64_t r = 0; r < rows; ++r) s0 += d_y(r, 0);
    EXPECT_NEAR(first(0, 0), 0.5 * s0, 1e-4);
  }
}

}  // namespace
}  // namespace apb::nn
