// Theorem 2 (apb.md §9) as numbers: if the meta-trained backbone f_meta and the ideal f* are
// both L-Lipschitz and agree on the meta-training inputs Ḡ, the adaptation error over the test
// inputs X_t = {g_t(s)} is at most 2 · L · ‖h_t‖_op · |X_OOD| · ε_max, where X_OOD are the test
// inputs farther than `threshold` from Ḡ and ε_max the largest such distance.
// L is bounded by the product of the layers' spectral norms (ReLU is 1-Lipschitz).
#pragma once

#include <vector>

#include <Eigen/Dense>

namespace apb::theory {

using PointSet = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct CoverageInputs {
  PointSet train_points;  // (num_train x ds) Ḡ: transformed states g_i(s) from meta-training
  PointSet test_points;   // (num_test x ds) X_t: transformed states g_t(s) of the adapted task
  double threshold = 0;   // a test input is OOD when its distance to Ḡ exceeds this
  std::vector<Eigen::MatrixXd> layers;  // backbone weights, each (out x in), input layer first
  Eigen::MatrixXd h_weight;             // (da x da) weight of the task's output map h_t
};

struct CoverageResult {
  std::vector<double> distances;  // (num_test) Euclidean distance of each test input to Ḡ
  int num_ood = 0;                // |X_OOD|
  double eps_max = 0;             // max distance over X_OOD; 0 when X_OOD is empty
  double lipschitz = 0;           // L ≤ Π_l ‖W_l‖₂
  double h_op_norm = 0;           // ‖h_t‖_op = largest singular value
  double bound = 0;               // 2 · L · ‖h_t‖_op · |X_OOD| · ε_max
};

// Throws apb::Error on empty point sets, mismatched dimensions, non-finite points or weights,
// or a negative or infinite threshold.
CoverageResult ComputeCoverage(const CoverageInputs& in);

// Largest singular value of m.
double SpectralNorm(const Eigen::MatrixXd& m);

}  // namespace apb::theory
