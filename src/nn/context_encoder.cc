#include "nn/context_encoder.h"

#include <algorithm>
#include <cmath>

#include <oneapi/tbb/parallel_for.h>

#include "common/error.h"
#include "nn/diag_gaussian.h"
#include "nn/gaussian_kl.h"
#include "nn/product_of_gaussians.h"

namespace apb::nn {
namespace {

std::vector<int64_t> EncoderDims(const ContextEncoderConfig& c) {
  if (c.in_dim <= 0 || c.latent <= 0)
    throw Error("nn: ContextEncoderConfig in_dim and latent must be positive");
  std::vector<int64_t> dims = {c.in_dim};
  dims.insert(dims.end(), c.hidden.begin(), c.hidden.end());
  dims.push_back(2 * c.latent);
  return dims;
}

double Softplus(double x) { return x > 20.0 ? x : std::log1p(std::exp(x)); }
double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

}  // namespace

ContextEncoder::ContextEncoder(ParamSet& params, const std::string& name,
                               const ContextEncoderConfig& config, int group)
    : config_(config),
      mlp_(params, name, 1, EncoderDims(config), Activation::kRelu, Activation::kNone, group) {}

ContextEncoderCache ContextEncoder::MakeCache(int64_t max_rows, int64_t max_tasks) const {
  const int64_t l = config_.latent;
  ContextEncoderCache c;
  c.capacity = max_rows;
  c.max_tasks = max_tasks;
  c.mlp = mlp_.MakeCache(max_rows);
  for (RowMatrix* m : {&c.factor_mean, &c.factor_var, &c.d_factor_mean, &c.d_factor_var})
    m->setZero(max_rows, l);
  c.d_out.setZero(max_rows, 2 * l);
  for (RowMatrix* m : {&c.mean, &c.var, &c.log_std, &c.eps, &c.z, &c.d_mean, &c.d_log_std, &c.d_var})
    m->setZero(max_tasks, l);
  c.kl.setZero(max_tasks, 1);
  c.d_kl.setZero(max_tasks, 1);
  return c;
}

void ContextEncoder::Infer(ConstMatrixView context, std::span<const int64_t> offsets,
                           ContextEncoderCache& c) const {
  const int64_t l = config_.latent;
  if (offsets.size() < 2) throw Error("nn: ContextEncoder::Infer needs at least one task");
  const int64_t rows = offsets.back(), tasks = static_cast<int64_t>(offsets.size()) - 1;
  if (rows > c.capacity || tasks > c.max_tasks)
    throw Error("nn: ContextEncoder::Infer: " + std::to_string(rows) + " rows of " +
                std::to_string(tasks) + " tasks exceed the cache's " +
                std::to_string(c.capacity) + " rows of " + std::to_string(c.max_tasks));
  CheckShape("ContextEncoder context", context, rows, config_.in_dim);
  c.tasks = tasks;
  c.offsets.assign(offsets.begin(), offsets.end());
  mlp_.Forward(context, rows, c.mlp);
  const ConstMatrixView out = mlp_.Output(c.mlp, rows);
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t j = 0; j < l; ++j) {
      c.factor_mean(r, j) = out.Row(r)[j];
      c.factor_var(r, j) = std::max(static_cast<float>(Softplus(out.Row(r)[l + j])), kMinFactorVar);
    }
  }
  ProductOfGaussians(TopRows(c.factor_mean, rows), TopRows(c.factor_var, rows), offsets,
                     TopRows(c.mean, tasks), TopRows(c.var, tasks));
  for (int64_t k = 0; k < tasks; ++k)
    for (int64_t j = 0; j < l; ++j)
      c.log_std(k, j) = static_cast<float>(0.5 * std::log(static_cast<double>(c.var(k, j))));
  GaussianKlToStandard({TopRows(c.mean, tasks), TopRows(c.log_std, tasks)}, TopRows(c.kl, tasks));
}

void ContextEncoder::SampleZ(std::span<Rng> streams, ContextEncoderCache& c) const {
  const MatrixView eps = TopRows(c.eps, c.tasks);
  SampleStandardNormal(streams, eps);
  GaussianSample({TopRows(c.mean, c.tasks), TopRows(c.log_std, c.tasks)}, eps,
                 TopRows(c.z, c.tasks));
}

double ContextEncoder::KlSum(const ContextEncoderCache& c) const {
  double sum = 0.0;
  for (int64_t k = 0; k < c.tasks; ++k) sum += c.kl(k, 0);
  return sum;
}

void ContextEncoder::OutputGradient(ConstMatrixView d_z, float kl_weight,
                                    ContextEncoderCache& c) const {
  const int64_t l = config_.latent, tasks = c.tasks, rows = c.offsets.back();
  const DiagGaussian q{TopRows(c.mean, tasks), TopRows(c.log_std, tasks)};
  const DiagGaussianGrad d_q{TopRows(c.d_mean, tasks), TopRows(c.d_log_std, tasks)};
  c.d_mean.topRows(tasks).setZero();
  c.d_log_std.topRows(tasks).setZero();
  if (d_z.data != nullptr) {
    CheckShape("ContextEncoder d_z", d_z, tasks, l);
    GaussianSampleBackward(q, TopRows(c.eps, tasks), d_z, d_q);
  }
  c.d_kl.topRows(tasks).setConstant(kl_weight);
  GaussianKlToStandardBackward(q, TopRows(c.d_kl, tasks), d_q);
  // log_std = log(var) / 2
  for (int64_t k = 0; k < tasks; ++k)
    for (int64_t j = 0; j < l; ++j) c.d_var(k, j) = c.d_log_std(k, j) / (2.0f * c.var(k, j));
  ProductOfGaussiansBackward(TopRows(c.factor_mean, rows), TopRows(c.factor_var, rows),
                             c.offsets, TopRows(c.mean, tasks), TopRows(c.var, tasks),
                             TopRows(c.d_mean, tasks), TopRows(c.d_var, tasks),
                             TopRows(c.d_factor_mean, rows), TopRows(c.d_factor_var, rows));
  const ConstMatrixView out = mlp_.Output(c.mlp, rows);
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t j = 0; j < l; ++j) {
      c.d_out(r, j) = c.d_factor_mean(r, j);
      const double pre = out.Row(r)[l + j];
      // the clamp passes no gradient where it bites
      const bool clamped = Softplus(pre) < kMinFactorVar;
      c.d_out(r, l + j) = clamped ? 0.0f : static_cast<float>(c.d_factor_var(r, j) * Sigmoid(pre));
    }
  }
}

void ContextEncoder::Backward(ConstMatrixView context, ConstMatrixView d_z, float kl_weight,
                              ContextEncoderCache& c) {
  OutputGradient(d_z, kl_weight, c);
  const int64_t rows = c.offsets.back();
  mlp_.Backward(context, TopRows(c.d_out, rows), rows, c.mlp, 1.0f, /*param_grads=*/true, nullptr);
}

void ContextEncoder::BackwardByTask(ConstMatrixView context, ConstMatrixView d_z,
                                    float kl_weight, ContextEncoderCache& c, float* parts,
                                    int64_t stride) {
  OutputGradient(d_z, kl_weight, c);
  const std::span<const float> values = mlp_.params().values();
  const int64_t size = mlp_.params().size(), rows = c.offsets.back();
  const ConstMatrixView d_out = TopRows(c.d_out, rows);
  tbb::parallel_for(int64_t{0}, c.tasks, [&](int64_t k) {
    const std::span<float> grads(parts + k * stride, size);
    std::fill(grads.begin(), grads.end(), 0.0f);
    const int64_t r0 = c.offsets[k], n = c.offsets[k + 1] - r0;
    mlp_.BackwardRows(values, grads, 0, context, d_out, r0, n, c.mlp, 1.0f, true, nullptr,
                      Exec::kSerial);
  });
}

}  // namespace apb::nn
