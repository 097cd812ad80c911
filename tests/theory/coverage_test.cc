#include "theory/coverage.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/rng.h"

namespace apb::theory {
namespace {

CoverageInputs HandMadeInputs() {
  CoverageInputs in;
  in.train_points.resize(2, 2);
  in.train_points << 0, 0,  //
      1, 0;
  in.test_points.resize(3, 2);
  in.test_points << 0, 0.5,  // 0.5 from (0,0): inside the threshold
      4, 0,                  // 3 from (1,0)
      1, 3;                  // 3 from (1,0)
  in.threshold = 1.0;
  Eigen::MatrixXd w1(2, 2), w2(2, 2);
  w1 << 2, 1, 1, 2;  // symmetric, eigenvalues 3 and 1: ‖w1‖₂ = 3
  w2 << 0, 2, 1, 0;  // singular values 2 and 1: ‖w2‖₂ = 2
  in.layers = {w1, w2};
  in.h_weight.resize(2, 2);
  in.h_weight << 0.5, 0, 0, -1.5;  // ‖h‖_op = 1.5
  return in;
}

TEST(CoverageTest, HandComputedTwoLayerNetwork) {
  const CoverageResult r = ComputeCoverage(HandMadeInputs());
  ASSERT_EQ(r.distances.size(), 3u);
  EXPECT_NEAR(r.distances[0], 0.5, 1e-15);
  EXPECT_NEAR(r.distances[1], 3.0, 1e-15);
  EXPECT_NEAR(r.distances[2], 3.0, 1e-15);
  EXPECT_EQ(r.num_ood, 2);
  EXPECT_NEAR(r.eps_max, 3.0, 1e-15);
  EXPECT_NEAR(r.lipschitz, 6.0, 1e-12);
  EXPECT_NEAR(r.h_op_norm, 1.5, 1e-12);
  EXPECT_NEAR(r.bound, 2 * 6.0 * 1.5 * 2 * 3.0, 1e-10);  // = 108
}

TEST(CoverageTest, ThresholdAboveAllDistancesGivesZeroBound) {
  CoverageInputs in = HandMadeInputs();
  in.threshold = 3.0;  // strictly greater counts, so distance 3 is in-distribution
  const CoverageResult r = ComputeCoverage(in);
  EXPECT_EQ(r.num_ood, 0);
  EXPECT_EQ(r.eps_max, 0.0);
  EXPECT_EQ(r.bound, 0.0);
}

TEST(CoverageTest, LipschitzBoundHoldsForAReluNetwork) {
  Rng rng(3, 0);
  std::vector<Eigen::MatrixXd> layers = {Eigen::MatrixXd(5, 3), Eigen::MatrixXd(2, 5)};
  for (auto& w : layers) {
    for (int i = 0; i < w.size(); ++i) w(i) = rng.Normal();
  }
  double bound = 1.0;
  for (const auto& w : layers) bound *= SpectralNorm(w);
  const auto f = [&](const Eigen::VectorXd& x) {
    return Eigen::VectorXd(layers[1] * (layers[0] * x).cwiseMax(0.0));
  };
  for (int k = 0; k < 200; ++k) {
    Eigen::VectorXd x(3), y(3);
    for (int i = 0; i < 3; ++i) x(i) = rng.Normal(), y(i) = rng.Normal();
    EXPECT_LE((f(x) - f(y)).norm(), bound * (x - y).norm() * (1 + 1e-12));
  }
}

TEST(CoverageTest, RejectsMismatchedShapes) {
  CoverageInputs in = HandMadeInputs();
  in.test_points.resize(1, 3);
  in.test_points << 0, 0, 0;
  EXPECT_THROW(ComputeCoverage(in), Error);
  in = HandMadeInputs();
  in.layers[1].resize(2, 3);
  EXPECT_THROW(ComputeCoverage(in), Error);
  in = HandMadeInputs();
  in.h_weight.resize(3, 3);
  EXPECT_THROW(ComputeCoverage(in), Error);
  in = HandMadeInputs();
  in.threshold = -1;
  EXPECT_THROW(ComputeCoverage(in), Error);
  in = HandMadeInputs();
  in.train_points.resize(0, 2);
  EXPECT_THROW(ComputeCoverage(in), Error);
}

// One NaN used to give |X_OOD| = 0 and bound 0 (NaN > threshold is false): refused by name.
TEST(CoverageTest, RejectsNonFiniteInputsInsteadOfCallingThemInDistribution) {
  auto message = [](const CoverageInputs& in) {
    try {
      ComputeCoverage(in);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CoverageInputs in = HandMadeInputs();
  in.test_points(2, 1) = std::nan("");
  EXPECT_NE(message(in).find("test point 2 is not finite"), std::string::npos);
  in = HandMadeInputs();
  in.train_points(1, 0) = INFINITY;
  EXPECT_NE(message(in).find("meta-training point 1"), std::string::npos);
  in = HandMadeInputs();
  in.layers[0](0, 1) = std::nan("");
  EXPECT_NE(message(in).find("layer 0 holds non-finite"), std::string::npos);
  in = HandMadeInputs();
  in.h_weight(1, 1) = INFINITY;
  EXPECT_NE(message(in).find("h_t holds non-finite"), std::string::npos);
  in = HandMadeInputs();
  in.threshold = INFINITY;
  EXPECT_NE(message(in).find("threshold"), std::string::npos);
}

}  // namespace
}  // namespace apb::theory
