#include "rl/linear_baseline.h"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <string>

#include "common/error.h"

namespace apb::rl {

LinearBaseline::LinearBaseline(int obs_dim, double reg)
    : obs_dim_(obs_dim), reg_(reg), coeffs_(2 * obs_dim + 4, 0.0) {
  if (obs_dim < 1 || !(reg >= 0.0)) throw Error("linear baseline: obs_dim >= 1 and reg >= 0");
}

void LinearBaseline::Features(const float* obs, int64_t t, double* out) const {
  const double u = static_cast<double>(t) / 100.0;
  for (int j = 0; j < obs_dim_; ++j) {
    out[j] = obs[j];
    out[obs_dim_ + j] = double(obs[j]) * obs[j];
  }
  out[2 * obs_dim_] = u;
  out[2 * obs_dim_ + 1] = u * u;
  out[2 * obs_dim_ + 2] = u * u * u;
  out[2 * obs_dim_ + 3] = 1.0;
}

void LinearBaseline::Fit(nn::ConstMatrixView obs, std::span<const int64_t> t,
                         std::span<const float> targets) {
  nn::CheckShape("linear baseline obs", obs, obs.rows, obs_dim_);
  if (t.size() != static_cast<size_t>(obs.rows) || targets.size() != t.size())
    throw Error("linear baseline: obs, t and targets must have the same rows");
  const int f = num_features();
  Eigen::MatrixXd xtx = Eigen::MatrixXd::Zero(f, f);
  Eigen::VectorXd xty = Eigen::VectorXd::Zero(f);
  Eigen::VectorXd phi(f);
  for (int64_t r = 0; r < obs.rows; ++r) {
    Features(obs.Row(r), t[r], phi.data());
    xtx.selfadjointView<Eigen::Lower>().rankUpdate(phi);
    xty += phi * double(targets[r]);
  }
  xtx = xtx.selfadjointView<Eigen::Lower>();
  double reg = reg_;
  for (int attempt = 0; attempt < 5; ++attempt, reg *= 10.0) {
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(xtx + reg * Eigen::MatrixXd::Identity(f, f));
    if (ldlt.info() != Eigen::Success) continue;
    const Eigen::VectorXd w = ldlt.solve(xty);
    if (!w.allFinite()) continue;
    coeffs_.assign(w.data(), w.data() + f);
    reg_used_ = reg;
    return;
  }
  throw Error("linear baseline: the normal equations have no finite solution with ridge " +
              std::to_string(reg_) + " x 10^0..4 (non-finite observations or returns?)");
}

void LinearBaseline::Predict(nn::ConstMatrixView obs, std::span<const int64_t> t,
                             std::span<float> out) const {
  nn::CheckShape("linear baseline obs", obs, obs.rows, obs_dim_);
  std::vector<double> phi(num_features());
  for (int64_t r = 0; r < obs.rows; ++r) {
    Features(obs.Row(r), t[r], phi.data());
    double v = 0.0;
    for (int j = 0; j < num_features(); ++j) v += coeffs_[j] * phi[j];
    out[r] = static_cast<float>(v);
  }
}

}  // namespace apb::rl
