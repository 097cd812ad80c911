#include "nn/gemm.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <limits>
#include <string>

#include "nn/gemm_isa.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using testing::RandomMatrix;

// op(X) element (r, c) of a row-major X.
float OpAt(Trans t, const RowMatrix& x, int64_t r, int64_t c) {
  return t == Trans::kNo ? x(r, c) : x(c, r);
}

struct Case {
  Trans ta, tb;
  int64_t m, n, k;
};

class GemmTest : public ::testing::TestWithParam<Case> {};

TEST_P(GemmTest, MatchesNaiveOracle) {
  const Case c = GetParam();
  Rng rng(1);
  RowMatrix a = c.ta == Trans::kNo ? RandomMatrix(c.m, c.k, rng) : RandomMatrix(c.k, c.m, rng);
  RowMatrix b = c.tb == Trans::kNo ? RandomMatrix(c.k, c.n, rng) : RandomMatrix(c.n, c.k, rng);
  RowMatrix out = RandomMatrix(c.m, c.n, rng);
  RowMatrix expect(c.m, c.n);
  const float alpha = 0.7f, beta = -0.3f;
  for (int64_t i = 0; i < c.m; ++i)
    for (int64_t j = 0; j < c.n; ++j) {
      double s = 0;
      for (int64_t p = 0; p < c.k; ++p) s += double(OpAt(c.ta, a, i, p)) * OpAt(c.tb, b, p, j);
      expect(i, j) = static_cast<float>(alpha * s + beta * out(i, j));
    }
  Gemm(c.ta, c.tb, c.m, c.n, c.k, alpha, a.data(), a.cols(), b.data(), b.cols(), beta, out.data(),
       out.cols(), Exec::kParallel);
  testing::ExpectNear(View(out), View(expect), 1e-4 * std::sqrt(double(c.k)), "gemm");
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, GemmTest,
    ::testing::Values(
        Case{Trans::kNo, Trans::kNo, 300, 130, 600}, Case{Trans::kNo, Trans::kYes, 257, 129, 23},
        Case{Trans::kYes, Trans::kNo, 129, 300, 513}, Case{Trans::kYes, Trans::kYes, 5, 7, 3},
        Case{Trans::kNo, Trans::kYes, 256, 1, 256}, Case{Trans::kYes, Trans::kNo, 1, 300, 257},
        Case{Trans::kNo, Trans::kYes, 1, 140, 9},
        // wide outputs (the AVX-512 kernel): ragged row blocks and column strips,
        // fewer rows than one register block, several k panels
        Case{Trans::kYes, Trans::kYes, 37, 70, 300}, Case{Trans::kNo, Trans::kNo, 3, 40, 5},
        Case{Trans::kNo, Trans::kYes, 13, 32, 1}));

TEST(Gemm, BetaZeroIgnoresNaNInOutput) {
  for (const int64_t n : {1, 5, 40}) {  // the dot kernel and the chain kernel
    Rng rng(2);
    RowMatrix a = RandomMatrix(9, 300, rng), b = RandomMatrix(n, 300, rng);
    RowMatrix c = RowMatrix::Constant(9, n, std::numeric_limits<float>::quiet_NaN());
    Gemm(Trans::kNo, Trans::kYes, 9, n, 300, 1.0f, a.data(), 300, b.data(), 300, 0.0f, c.data(), n,
         Exec::kSerial);
    EXPECT_TRUE(c.allFinite()) << "n = " << n;
  }
}

TEST(Gemm, BetaOneAccumulatesAndLeavesOtherColumnsAlone) {
  // C is a 10 x 40 block inside a wider buffer (ldc 50): columns 40..49 must stay untouched
  Rng rng(4);
  RowMatrix a = RandomMatrix(10, 300, rng), b = RandomMatrix(300, 40, rng);
  RowMatrix c = RandomMatrix(10, 50, rng);
  const RowMatrix before = c;
  Gemm(Trans::kNo, Trans::kNo, 10, 40, 300, 1.0f, a.data(), 300, b.data(), 40, 1.0f, c.data(), 50,
       Exec::kSerial);
  const RowMatrix expect = before.leftCols(40) + a * b;
  EXPECT_LT((c.leftCols(40) - expect).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_TRUE(c.rightCols(10) == before.rightCols(10));
}

TEST(Gemm, RowPanelEqualsTheSameRowsOfTheWholeProduct) {
  // the SIMD kernels' promise (gemm.h); Eigen's kernel keeps no such promise
  if (std::string(GemmKernelName()) == "eigen") GTEST_SKIP() << "built without AVX2";
  for (const int64_t n : {1, 6, 23, 32, 256}) {
    Rng rng(5);
    RowMatrix a = RandomMatrix(300, 64, rng), b = RandomMatrix(n, 64, rng);
    RowMatrix whole(300, n), panel(37, n);
    Gemm(Trans::kNo, Trans::kYes, 300, n, 64, 1.0f, a.data(), 64, b.data(), 64, 0.0f, whole.data(),
         n, Exec::kParallel);
    Gemm(Trans::kNo, Trans::kYes, 37, n, 64, 1.0f, a.data() + 101 * 64, 64, b.data(), 64, 0.0f,
         panel.data(), n, Exec::kSerial);
    EXPECT_TRUE(testing::BitEqual({panel.data(), size_t(panel.size())},
                                  {whole.data() + 101 * n, size_t(panel.size())}))
        << "n = " << n;
  }
}

TEST(Gemm, LargeProductsTileDifferentlyWithTheSameBits) {
  // m, n >= 2 * kTileLarge: large tiles; 100-row panels: the ordinary ones
  if (std::string(GemmKernelName()) == "eigen") GTEST_SKIP() << "built without AVX2";
  const int64_t m = 1100, n = 1030, k = 300;
  for (const Trans ta : {Trans::kNo, Trans::kYes}) {
    Rng rng(7);
    RowMatrix a = ta == Trans::kNo ? RandomMatrix(m, k, rng) : RandomMatrix(k, m, rng);
    RowMatrix b = RandomMatrix(k, n, rng);
    RowMatrix whole(m, n), panels(m, n);
    Gemm(ta, Trans::kNo, m, n, k, 1.0f, a.data(), a.cols(), b.data(), n, 0.0f, whole.data(), n,
         Exec::kParallel);
    for (int64_t r0 = 0; r0 < m; r0 += 100) {
      const float* a0 = ta == Trans::kNo ? a.data() + r0 * k : a.data() + r0;
      Gemm(ta, Trans::kNo, 100, n, k, 1.0f, a0, a.cols(), b.data(), n, 0.0f,
           panels.data() + r0 * n, n, Exec::kSerial);
    }
    EXPECT_TRUE(whole == panels);
    for (int64_t s = 0; s < 50; ++s) {  // and some elements against the oracle
      const int64_t i = (s * 389) % m, j = (s * 211) % n;
      double expect = 0;
      for (int64_t p = 0; p < k; ++p) expect += double(OpAt(ta, a, i, p)) * b(p, j);
      EXPECT_NEAR(whole(i, j), expect, 1e-3 * (1 + std::abs(expect)));
    }
  }
}

TEST(Gemm, KernelNameNamesTheBuildsInstructionSet) {
  const std::string name = GemmKernelName();
#if defined(__AVX512F__)
  EXPECT_EQ(name, "avx512 8x32");
#elif defined(__AVX2__) && defined(__FMA__)
  EXPECT_EQ(name, "avx2 6x16");
#else
  EXPECT_EQ(name, "eigen");
#endif
}

// Narrow products take the dot kernel (forward, k >= kDotMinDepth) or the transposed chain
// kernel (weight gradients); the rest the chain kernel. Which one shows in the bits.
TEST(Gemm, RunsTheKernelItsShapeCallsFor) {
  const gemm::IsaKernels* isa = gemm::Avx512Kernels() ? gemm::Avx512Kernels() : gemm::Avx2Kernels();
  if (isa == nullptr) GTEST_SKIP() << "built without AVX2";
  EXPECT_EQ(gemm::ChooseTile(Trans::kNo, Trans::kYes, 6, 256), isa->dot);
  EXPECT_EQ(gemm::ChooseTile(Trans::kNo, Trans::kYes, 6, 17), isa->chain);
  EXPECT_EQ(gemm::ChooseTile(Trans::kNo, Trans::kYes, 32, 256), isa->chain);
  EXPECT_EQ(gemm::ChooseTile(Trans::kYes, Trans::kNo, 23, 256), isa->chain_t);
  EXPECT_EQ(gemm::ChooseTile(Trans::kYes, Trans::kNo, 32, 256), isa->chain);
  EXPECT_EQ(gemm::ChooseTile(Trans::kNo, Trans::kNo, 23, 256), isa->chain);
  Rng rng(6);
  RowMatrix a = RandomMatrix(50, 256, rng), b = RandomMatrix(6, 256, rng);
  RowMatrix c(50, 6), direct(50, 6);
  Gemm(Trans::kNo, Trans::kYes, 50, 6, 256, 1.0f, a.data(), 256, b.data(), 256, 0.0f, c.data(), 6,
       Exec::kParallel);
  gemm::RunTiles(isa->dot,
                 {Trans::kNo, Trans::kYes, 50, 6, 256, 1.0f, a.data(), 256, b.data(), 256, 0.0f,
                  direct.data(), 6},
                 Exec::kSerial);
  EXPECT_TRUE(c == direct);
}

TEST(Gemm, BitIdenticalOnOneAndTwoThreads) {
  Rng rng(3);
  RowMatrix a = RandomMatrix(700, 300, rng), b = RandomMatrix(700, 260, rng);
  RowMatrix c1(300, 260), c2(300, 260);
  // the shape of a weight gradient: a reduction over 700 rows
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    Gemm(Trans::kYes, Trans::kNo, 300, 260, 700, 1.0f, a.data(), 300, b.data(), 260, 0.0f,
         c1.data(), 260, Exec::kParallel);
  }
  {
    tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
    Gemm(Trans::kYes, Trans::kNo, 300, 260, 700, 1.0f, a.data(), 300, b.data(), 260, 0.0f,
         c2.data(), 260, Exec::kParallel);
  }
  EXPECT_TRUE(testing::BitEqual({c1.data(), size_t(c1.size())}, {c2.data(), size_t(c2.size())}));
  RowMatrix c3(300, 260);
  Gemm(Trans::kYes, Trans::kNo, 300, 260, 700, 1.0f, a.data(), 300, b.data(), 260, 0.0f, c3.data(),
       260, Exec::kSerial);
  EXPECT_TRUE(testing::BitEqual({c1.data(), size_t(c1.size())}, {c3.data(), size_t(c3.size())}));
}

}  // namespace
}  // namespace apb::nn
