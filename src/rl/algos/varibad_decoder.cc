#include "rl/algos/varibad_decoder.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include "common/error.h"
#include "nn/activation.h"
#include "nn/gemm.h"
#include "rl/algos/network_dims.h"

namespace apb::rl {
namespace {

constexpr int64_t kPairGrain = 1024;   // pairs per parallel block
constexpr int64_t kColumnBlock = 16;   // columns of one per-step gradient task (64 bytes)

nn::MatrixView Top(nn::RowMatrix& m, int64_t rows, int64_t cols) { return {m.data(), rows, cols}; }

}  // namespace

PairDecoder::PairDecoder(nn::ParamSet& params, const std::string& name, int64_t latent,
                         int64_t x_dim, const std::vector<int64_t>& hidden, int64_t out, int group)
    : mlp_(std::make_unique<nn::Mlp>(params, name, 1, MlpDims(latent + x_dim, hidden, out),
                                     nn::Activation::kRelu, nn::Activation::kNone, group)),
      latent_(latent) {}

nn::Activation PairDecoder::LayerActivation(int l) const {
  return l + 1 < mlp_->num_layers() ? nn::Activation::kRelu : nn::Activation::kNone;
}

nn::ConstMatrixView PairDecoder::Forward(nn::ConstMatrixView z, nn::ConstMatrixView x,
                                         std::span<const int64_t> step, int64_t per_latent) {
  const std::vector<int64_t>& dims = mlp_->dims();
  const int64_t in = dims[0], width = dims[1], x_dim = in - latent_;
  if (z.cols != latent_ || x.cols != x_dim || per_latent <= 0 ||
      static_cast<int64_t>(step.size()) != z.rows * per_latent) {
    throw Error("PairDecoder: z (" + std::to_string(z.rows) + " x " + std::to_string(z.cols) +
                "), x (" + std::to_string(x.rows) + " x " + std::to_string(x.cols) + ") and " +
                std::to_string(step.size()) + " pairs do not fit latent " +
                std::to_string(latent_) + ", inputs " + std::to_string(x_dim));
  }
  for (int64_t s : step) APB_CHECK(s >= 0 && s < x.rows);
  z_ = z, x_ = x, step_ = step, per_latent_ = per_latent;
  pairs_ = static_cast<int64_t>(step.size());
  out_.resize(mlp_->num_layers());
  for (int l = 0; l < mlp_->num_layers(); ++l) out_[l].resize(pairs_, dims[l + 1]);

  const nn::StackedAffine& first = mlp_->layer(0);
  const float* w = first.Weight(0);  // (width x in): columns [0, latent) read z, the rest x
  per_latent_rows_.resize(z.rows, width);
  nn::Gemm(nn::Trans::kNo, nn::Trans::kYes, z.rows, width, latent_, 1.0f, z.data, latent_, w, in,
           0.0f, per_latent_rows_.data(), width, nn::Exec::kParallel);
  per_step_rows_.resize(x.rows, width);
  nn::Gemm(nn::Trans::kNo, nn::Trans::kYes, x.rows, width, x_dim, 1.0f, x.data, x_dim,
           w + latent_, in, 0.0f, per_step_rows_.data(), width, nn::Exec::kParallel);
  per_step_rows_.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(first.Bias(0), width);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, pairs_, kPairGrain),
                    [&](const tbb::blocked_range<int64_t>& r) {
                      for (int64_t i = r.begin(); i < r.end(); ++i) {
                        out_[0].row(i) = per_latent_rows_.row(i / per_latent_) +
                                         per_step_rows_.row(step_[i]);
                      }
                    });
  nn::ActivationForward(LayerActivation(0), out_[0].size(), out_[0].data(), nn::Exec::kParallel);
  for (int l = 1; l < mlp_->num_layers(); ++l) {
    mlp_->layer(l).Forward(nn::View(out_[l - 1]), pairs_, nn::View(out_[l]));
    nn::ActivationForward(LayerActivation(l), out_[l].size(), out_[l].data(), nn::Exec::kParallel);
  }
  return nn::View(out_.back());
}

void PairDecoder::Backward(nn::ConstMatrixView d_out, nn::MatrixView d_z) {
  const std::vector<int64_t>& dims = mlp_->dims();
  const int n = mlp_->num_layers();
  const int64_t in = dims[0], width = dims[1], x_dim = in - latent_;
  nn::CheckShape("PairDecoder d_out", d_out, pairs_, dims[n]);
  nn::CheckShape("PairDecoder d_z", d_z, z_.rows, latent_);
  const int64_t widest = *std::max_element(dims.begin() + 1, dims.end());
  grad_a_.resize(pairs_, widest);
  grad_b_.resize(pairs_, widest);
  // d_pre: the gradient at layer l's pre-activation; the layers above the first as the Mlp's
  nn::MatrixView d_pre = Top(grad_a_, pairs_, dims[n]);
  const float* d_y = d_out.data;
  for (int l = n - 1; l >= 0; --l) {
    nn::ActivationBackward(LayerActivation(l), out_[l].size(), out_[l].data(), d_y, d_pre.data,
                           nn::Exec::kParallel);
    if (l == 0) break;
    nn::MatrixView d_x = Top(d_pre.data == grad_a_.data() ? grad_b_ : grad_a_, pairs_, dims[l]);
    mlp_->layer(l).Backward(nn::View(out_[l - 1]), d_pre, pairs_, 1.0f, true, &d_x);
    d_pre = d_x;
    d_y = d_x.data;
  }

  // the first layer: each latent's row sums its own per_latent pairs, each step's row the
  // pairs that read it, both in pair order
  per_latent_rows_.setZero(z_.rows, width);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, z_.rows, kPairGrain / per_latent_ + 1),
                    [&](const tbb::blocked_range<int64_t>& r) {
                      for (int64_t k = r.begin(); k < r.end(); ++k) {
                        for (int64_t i = k * per_latent_; i < (k + 1) * per_latent_; ++i) {
                          per_latent_rows_.row(k) +=
                              Eigen::Map<const Eigen::RowVectorXf>(d_pre.Row(i), width);
                        }
                      }
                    });
  per_step_rows_.setZero(x_.rows, width);
  const int64_t blocks = (width + kColumnBlock - 1) / kColumnBlock;
  tbb::parallel_for(int64_t{0}, blocks, [&](int64_t b) {
    const int64_t c0 = b * kColumnBlock, c1 = std::min(width, c0 + kColumnBlock);
    for (int64_t i = 0; i < pairs_; ++i) {
      float* dst = per_step_rows_.row(step_[i]).data();
      const float* src = d_pre.Row(i);
      for (int64_t c = c0; c < c1; ++c) dst[c] += src[c];
    }
  });
  nn::StackedAffine& first = mlp_->layer(0);
  if (first.WritesWeightGrads(true)) {
    float* wg = first.WeightGrad(0);
    nn::Gemm(nn::Trans::kYes, nn::Trans::kNo, width, latent_, z_.rows, 1.0f,
             per_latent_rows_.data(), width, z_.data, latent_, 1.0f, wg, in, nn::Exec::kParallel);
    nn::Gemm(nn::Trans::kYes, nn::Trans::kNo, width, x_dim, x_.rows, 1.0f, per_step_rows_.data(),
             width, x_.data, x_dim, 1.0f, wg + latent_, in, nn::Exec::kParallel);
    Eigen::Map<Eigen::RowVectorXf>(first.BiasGrad(0), width) += per_step_rows_.colwise().sum();
  }
  nn::Gemm(nn::Trans::kNo, nn::Trans::kNo, z_.rows, latent_, width, 1.0f, per_latent_rows_.data(),
           width, first.Weight(0), in, 0.0f, d_z.data, latent_, nn::Exec::kParallel);
}

}  // namespace apb::rl
