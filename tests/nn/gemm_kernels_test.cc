// Every GEMM kernel this build carries (gemm_isa.h: the AVX-512 and AVX2 families where the
// target CPU has them, and Eigen's), called through Gemm's tiling, against the naive oracle:
// ragged shapes (m, n, k off every block size), each transposition the kernel serves, alpha
// and beta cases, leading dimensions wider than the matrices; and the bit-level promises the
// determinism rests on.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "nn/gemm_isa.h"
#include "test_util.h"

namespace apb::nn {
namespace {

using gemm::Problem;
using gemm::RunTiles;
using gemm::TileFn;

struct Kernel {
  std::string name;
  TileFn fn;
  std::vector<std::pair<Trans, Trans>> trans;  // what it serves
  bool simd;
};

const std::vector<std::pair<Trans, Trans>> kAllTrans = {{Trans::kNo, Trans::kNo},
                                                        {Trans::kNo, Trans::kYes},
                                                        {Trans::kYes, Trans::kNo},
                                                        {Trans::kYes, Trans::kYes}};

std::vector<Kernel> Kernels() {
  std::vector<Kernel> out{{"eigen", gemm::EigenTile, kAllTrans, false}};
  for (const gemm::IsaKernels* isa : {gemm::Avx512Kernels(), gemm::Avx2Kernels()}) {
    if (isa == nullptr) continue;
    const std::string n = isa->name;
    out.push_back({n + " chain", isa->chain, kAllTrans, true});
    out.push_back({n + " chain_t", isa->chain_t, {{Trans::kYes, Trans::kNo}}, true});
    out.push_back({n + " dot", isa->dot, {{Trans::kNo, Trans::kYes}}, true});
  }
  return out;
}

// Operands of one product with leading dimensions wider than needed, C's padding columns set
// to a sentinel.
struct Operands {
  Trans ta, tb;
  int64_t m, n, k;
  RowMatrix a, b, c;
  static constexpr float kSentinel = 1234.5f;
  Operands(Trans ta_, Trans tb_, int64_t m_, int64_t n_, int64_t k_, Rng& rng)
      : ta(ta_), tb(tb_), m(m_), n(n_), k(k_) {
    a = ta == Trans::kNo ? testing::RandomMatrix(m, k + 3, rng)
                         : testing::RandomMatrix(k, m + 3, rng);
    b = tb == Trans::kNo ? testing::RandomMatrix(k, n + 2, rng)
                         : testing::RandomMatrix(n, k + 2, rng);
    c = testing::RandomMatrix(m, n + 5, rng);
    c.rightCols(5).setConstant(kSentinel);
  }
  Problem Make(float alpha, float beta) {
    return {ta,       tb,       m,        n,    k,        alpha,   a.data(),
            a.cols(), b.data(), b.cols(), beta, c.data(), c.cols()};
  }
  RowMatrix Oracle(float alpha, float beta) const {
    RowMatrix out = c;
    testing::NaiveGemm(ta == Trans::kYes, tb == Trans::kYes, m, n, k, alpha, a.data(), a.cols(),
                       b.data(), b.cols(), beta, out.data(), out.cols());
    return out;
  }
};

std::string Describe(const Kernel& kern, const Operands& o) {
  return kern.name + (o.ta == Trans::kYes ? " T" : " N") + (o.tb == Trans::kYes ? "T" : "N") +
         " m=" + std::to_string(o.m) + " n=" + std::to_string(o.n) + " k=" + std::to_string(o.k);
}

constexpr int64_t kMs[] = {1, 7, 13, 70, 300};
constexpr int64_t kNs[] = {1, 6, 17, 23, 33, 260};
constexpr int64_t kKs[] = {1, 17, 64, 300};
constexpr float kAlphaBeta[][2] = {{1.0f, 0.0f}, {0.7f, -0.3f}, {1.0f, 1.0f}, {-2.0f, 0.5f}};

TEST(GemmKernels, MatchOracleOnRaggedShapes) {
  Rng rng(11);
  int case_index = 0;
  for (const Kernel& kern : Kernels())
    for (const auto& [ta, tb] : kern.trans)
      for (const int64_t m : kMs)
        for (const int64_t n : kNs)
          for (const int64_t k : kKs) {
            const auto& ab = kAlphaBeta[case_index++ % 4];
            Operands o(ta, tb, m, n, k, rng);
            const RowMatrix expect = o.Oracle(ab[0], ab[1]);
            RunTiles(kern.fn, o.Make(ab[0], ab[1]),
                     case_index % 2 ? Exec::kParallel : Exec::kSerial);
            const std::string what = Describe(kern, o);
            ASSERT_TRUE((o.c.rightCols(5).array() == Operands::kSentinel).all())
                << what << ": wrote past n";
            const double tol = 1e-5 * std::sqrt(double(k)) * (1 + std::abs(ab[0]));
            testing::ExpectNear(View(o.c), View(expect), tol, what.c_str());
            if (::testing::Test::HasFatalFailure()) return;
          }
}

TEST(GemmKernels, BetaZeroIgnoresNaNInC) {
  Rng rng(12);
  for (const Kernel& kern : Kernels())
    for (const auto& [ta, tb] : kern.trans) {
      Operands o(ta, tb, 13, 23, 70, rng);
      o.c.leftCols(23).setConstant(std::numeric_limits<float>::quiet_NaN());
      RunTiles(kern.fn, o.Make(1.0f, 0.0f), Exec::kSerial);
      EXPECT_TRUE(o.c.leftCols(23).allFinite()) << Describe(kern, o);
    }
}

TEST(GemmKernels, NaNInAnOperandReachesExactlyItsRowOrColumn) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Rng rng(13);
  for (const Kernel& kern : Kernels())
    for (const auto& [ta, tb] : kern.trans)
      for (const int64_t n : {6, 23, 40}) {
        Operands o(ta, tb, 13, n, 70, rng);
        // op(A)(5, 9) and op(B)(30, 2) are NaN: row 5 and column 2 of C, nothing else
        (ta == Trans::kNo ? o.a(5, 9) : o.a(9, 5)) = nan;
        (tb == Trans::kNo ? o.b(30, 2) : o.b(2, 30)) = nan;
        RunTiles(kern.fn, o.Make(1.0f, 0.0f), Exec::kSerial);
        for (int64_t i = 0; i < o.m; ++i)
          for (int64_t j = 0; j < n; ++j)
            ASSERT_EQ(std::isnan(o.c(i, j)), i == 5 || j == 2)
                << Describe(kern, o) << " at (" << i << ", " << j << ")";
      }
}

// What makes results independent of the thread count: any tiling, and any row panel a caller
// computes on its own, gives the same bits as the whole product.
TEST(GemmKernels, RowPanelsAndTilingsGiveTheSameBits) {
  Rng rng(14);
  for (const Kernel& kern : Kernels()) {
    if (!kern.simd) continue;  // Eigen's kernel makes no such promise
    for (const auto& [ta, tb] : kern.trans)
      for (const int64_t n : {1, 6, 17, 40, 300}) {
        Operands o(ta, tb, 300, n, 300, rng);
        RunTiles(kern.fn, o.Make(0.5f, 0.0f), Exec::kSerial);
        const RowMatrix whole = o.c;
        RunTiles(kern.fn, o.Make(0.5f, 0.0f), Exec::kParallel);  // 128-row tiles
        EXPECT_TRUE(o.c == whole) << Describe(kern, o) << ": parallel tiles";
        const int64_t r0 = 101, rows = 37;  // off every block boundary
        RowMatrix panel = RowMatrix::Zero(rows, n);
        const float* a0 = ta == Trans::kNo ? o.a.data() + r0 * o.a.cols() : o.a.data() + r0;
        const Problem p{ta,         tb,         rows,       n,    o.k,          0.5f, a0,
                        o.a.cols(), o.b.data(), o.b.cols(), 0.0f, panel.data(), n};
        RunTiles(kern.fn, p, Exec::kSerial);
        EXPECT_TRUE(panel == whole.block(r0, 0, rows, n)) << Describe(kern, o) << ": row panel";
      }
  }
}

// The chain kernels sum in one order whatever their register layout or instruction set, and so
// do the dot kernels: the AVX2 and AVX-512 builds compute the same bits.
TEST(GemmKernels, SameBitsAcrossOrientationsAndInstructionSets) {
  const gemm::IsaKernels* isas[] = {gemm::Avx512Kernels(), gemm::Avx2Kernels()};
  Rng rng(15);
  for (const auto& [ta, tb] : kAllTrans)
    for (const int64_t n : {1, 6, 23, 40})
      for (const int64_t k : {5, 64, 300}) {
        std::vector<std::pair<std::string, RowMatrix>> results;
        Operands o(ta, tb, 77, n, k, rng);
        const RowMatrix c0 = o.c;
        auto run = [&](const std::string& name, TileFn fn) {
          o.c = c0;
          RunTiles(fn, o.Make(0.7f, -0.3f), Exec::kSerial);
          results.emplace_back(name, o.c);
        };
        for (const gemm::IsaKernels* isa : isas) {
          if (isa == nullptr) continue;
          run(std::string(isa->name) + " chain", isa->chain);
          if (ta == Trans::kYes && tb == Trans::kNo)
            run(std::string(isa->name) + " chain_t", isa->chain_t);
        }
        for (size_t i = 1; i < results.size(); ++i)
          EXPECT_TRUE(results[i].second == results[0].second)
              << results[i].first << " vs " << results[0].first << " " << Describe({}, o);
        if (ta != Trans::kNo || tb != Trans::kYes || isas[0] == nullptr || isas[1] == nullptr)
          continue;
        o.c = c0;
        RunTiles(isas[0]->dot, o.Make(0.7f, -0.3f), Exec::kSerial);
        const RowMatrix dot512 = o.c;
        o.c = c0;
        RunTiles(isas[1]->dot, o.Make(0.7f, -0.3f), Exec::kSerial);
        EXPECT_TRUE(o.c == dot512) << "dot kernels differ, n=" << n << " k=" << k;
      }
}

}  // namespace
}  // namespace apb::nn
