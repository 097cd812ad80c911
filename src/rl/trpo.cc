#include "rl/trpo.h"

#include <cmath>
#include <vector>

#include "common/error.h"
#include "nn/flat_ops.h"

namespace apb::rl {

int ConjugateGradient(const LinearOperator& a, std::span<const float> b, int iterations,
                      double residual_tol, std::span<float> x) {
  if (x.size() != b.size()) throw Error("conjugate gradient: x and b differ in size");
  const size_t n = b.size();
  std::vector<float> r(b.begin(), b.end()), p(b.begin(), b.end()), ap(n);
  std::fill(x.begin(), x.end(), 0.0f);
  double rr = nn::Dot(r, r);
  int i = 0;
  while (i < iterations && rr >= residual_tol) {
    a(p, ap);
    const double alpha = rr / nn::Dot(p, ap);
    nn::Axpy(static_cast<float>(alpha), p, x);
    nn::Axpy(static_cast<float>(-alpha), ap, r);
    const double rr_new = nn::Dot(r, r);
    const float beta = static_cast<float>(rr_new / rr);
    for (size_t j = 0; j < n; ++j) p[j] = r[j] + beta * p[j];
    rr = rr_new;
    ++i;
  }
  return i;
}

TrpoResult TrpoStep(const TrpoConfig& config, std::span<float> theta, std::span<const float> grad,
                    double loss_before, const LinearOperator& fisher,
                    const std::function<LossAndKl(std::span<const float>)>& evaluate) {
  if (grad.size() != theta.size()) throw Error("trpo: the gradient and theta differ in size");
  const size_t n = theta.size();
  const float damping = static_cast<float>(config.cg_damping);
  const LinearOperator damped = [&](std::span<const float> v, std::span<float> out) {
    fisher(v, out);
    nn::Axpy(damping, v, out);
  };
  TrpoResult result{.loss_before = loss_before, .loss = loss_before};
  std::vector<float> dir(n), fdir(n), old(theta.begin(), theta.end()), trial(n);
  result.cg_iterations =
      ConjugateGradient(damped, grad, config.cg_iterations, config.cg_residual_tol, dir);
  damped(dir, fdir);
  const double shs = 0.5 * nn::Dot(dir, fdir);
  if (!(shs > 0.0) || !std::isfinite(shs)) return result;  // a zero gradient: no step
  const double scale = 1.0 / std::sqrt(shs / config.max_kl);  // s / λ, λ = √(sᵀFs / 2δ)
  double step = 1.0;
  for (int k = 0; k < config.line_search_steps; ++k, step *= config.backtrack_ratio) {
    for (size_t j = 0; j < n; ++j) trial[j] = old[j] - static_cast<float>(step * scale) * dir[j];
    const LossAndKl e = evaluate(trial);
    ++result.tries;
    if (e.loss < loss_before && e.kl < config.max_kl) {
      std::copy(trial.begin(), trial.end(), theta.begin());
      result.loss = e.loss;
      result.kl = e.kl;
      result.accepted = true;
      return result;
    }
  }
  std::copy(old.begin(), old.end(), theta.begin());
  return result;
}

}  // namespace apb::rl
