#include "theory/coverage.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "common/error.h"

namespace apb::theory {

namespace {

// The first row of `p` with a non-finite coordinate, or -1.
Eigen::Index FirstNonFiniteRow(const PointSet& p) {
  for (Eigen::Index r = 0; r < p.rows(); ++r)
    if (!p.row(r).allFinite()) return r;
  return -1;
}

void ValidateCoverage(const CoverageInputs& in) {
  if (in.train_points.rows() == 0) throw Error("coverage: the meta-training point set is empty");
  if (in.test_points.rows() == 0) throw Error("coverage: the test point set is empty");
  // a NaN distance compares false with the threshold: it would count as in-distribution
  if (const Eigen::Index r = FirstNonFiniteRow(in.train_points); r >= 0)
    throw Error("coverage: meta-training point " + std::to_string(r) + " is not finite");
  if (const Eigen::Index r = FirstNonFiniteRow(in.test_points); r >= 0)
    throw Error("coverage: test point " + std::to_string(r) + " is not finite");
  if (in.train_points.cols() != in.test_points.cols()) {
    throw Error("coverage: meta-training points have " + std::to_string(in.train_points.cols()) +
                " dimensions but test points " + std::to_string(in.test_points.cols()));
  }
  if (!(in.threshold >= 0.0) || !std::isfinite(in.threshold))
    throw Error("coverage: the distance threshold must be finite and >= 0");
  if (in.layers.empty()) throw Error("coverage: the backbone has no layers");
  Eigen::Index in_dim = in.train_points.cols();
  for (size_t l = 0; l < in.layers.size(); ++l) {
    if (in.layers[l].cols() != in_dim) {
      throw Error("coverage: layer " + std::to_string(l) + " takes " +
                  std::to_string(in.layers[l].cols()) + " inputs, expected " +
                  std::to_string(in_dim));
    }
    if (!in.layers[l].allFinite())
      throw Error("coverage: layer " + std::to_string(l) + " holds non-finite weights");
    in_dim = in.layers[l].rows();
  }
  if (!in.h_weight.allFinite()) throw Error("coverage: h_t holds non-finite weights");
  if (in.h_weight.cols() != in_dim) {
    throw Error("coverage: h_t takes " + std::to_string(in.h_weight.cols()) +
                " inputs but the backbone outputs " + std::to_string(in_dim));
  }
}

}  // namespace

double SpectralNorm(const Eigen::MatrixXd& m) {
  if (m.size() == 0) return 0.0;
  return Eigen::BDCSVD<Eigen::MatrixXd>(m).singularValues()(0);
}

CoverageResult ComputeCoverage(const CoverageInputs& in) {
  ValidateCoverage(in);
  CoverageResult result;
  result.distances.resize(in.test_points.rows());
  // brute force over Ḡ: exact distances, O(num_test · num_train · ds)
  for (Eigen::Index i = 0; i < in.test_points.rows(); ++i) {
    const double d2 =
        (in.train_points.rowwise() - in.test_points.row(i)).rowwise().squaredNorm().minCoeff();
    result.distances[i] = std::sqrt(d2);
    if (result.distances[i] > in.threshold) {
      ++result.num_ood;
      result.eps_max = std::max(result.eps_max, result.distances[i]);
    }
  }
  result.lipschitz = 1.0;
  for (const Eigen::MatrixXd& w : in.layers) result.lipschitz *= SpectralNorm(w);
  result.h_op_norm = SpectralNorm(in.h_weight);
  result.bound = 2.0 * result.lipschitz * result.h_op_norm * result.num_ood * result.eps_max;
  return result;
}

}  // namespace apb::theory
