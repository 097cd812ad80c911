#include "rl/algos/varibad_vae.h"

#include "nn/diag_gaussian.h"
#include "nn/gaussian_kl.h"
#include "nn/grad_clip.h"
#include "rl/algos/network_dims.h"

namespace apb::rl {
namespace {

constexpr uint64_t kInitStream = 0x7ae0'0000;

nn::MatrixView Rows(nn::RowMatrix& m, int64_t r0, int64_t n) {
  return {m.data() + r0 * m.cols(), n, m.cols()};
}
nn::ConstMatrixView View(const std::vector<float>& v, int64_t cols) {
  return {v.data(), static_cast<int64_t>(v.size()) / cols, cols};
}

}  // namespace

VaribadVae::VaribadVae(const VaribadVaeConfig& config, int obs_dim, int act_dim, uint64_t seed)
    : config_(config),
      obs_dim_(obs_dim),
      act_dim_(act_dim),
      encoder_(params_, "encoder", config.encoder, obs_dim, act_dim, params_.AddGroup("encoder")) {
  const int64_t x_dim = obs_dim + act_dim + (config_.decode_state ? 0 : obs_dim);
  const int64_t out = config_.decode_state ? obs_dim : 1;
  decoder_ = std::make_unique<PairDecoder>(params_, "decoder", config_.encoder.latent, x_dim,
                                           config_.decoder_hidden, out,
                                           params_.AddGroup("decoder"));
  params_.Allocate();
  Rng init(seed, kInitStream);
  encoder_.Init(init);
  decoder_->mlp().InitFanInUniform(0, init);
  adam_ = std::make_unique<nn::Adam>(params_, AdamWithLr(config_.learning_rate));
}

VaeSample VaribadVae::DrawSample(int64_t steps, int64_t batch, Rng& rng) const {
  VaeSample s;
  s.elbos = config_.elbo_samples > 0 ? config_.elbo_samples : steps + 1;
  s.decodes = config_.decode_samples > 0 ? config_.decode_samples : steps;
  s.elbo_t.resize(batch * s.elbos);
  for (int64_t i = 0; i < batch * s.elbos; ++i) {
    s.elbo_t[i] = config_.elbo_samples > 0 ? static_cast<int64_t>(rng.Below(steps + 1))
                                           : i % s.elbos;
  }
  s.decode_j.resize(batch * s.elbos * s.decodes);
  for (int64_t i = 0; i < static_cast<int64_t>(s.decode_j.size()); ++i) {
    s.decode_j[i] = config_.decode_samples > 0 ? static_cast<int64_t>(rng.Below(steps))
                                               : i % s.decodes;
  }
  s.eps.resize(batch * s.elbos, config_.encoder.latent);
  for (int64_t i = 0; i < s.eps.size(); ++i) s.eps.data()[i] = static_cast<float>(rng.Normal());
  return s;
}

// KL(q_t ‖ q_{t-1}) at every belief row, weighted by how often the sample chose it.
void VaribadVae::Kl(int64_t steps, int64_t batch, const VaeSample& sample, VaeLoss& loss) {
  const int64_t rows = steps * batch, all = rows + batch, latent = config_.encoder.latent;
  std::vector<double> w(all, 0.0);  // (T+1)*B: row t*B + b
  for (int64_t b = 0; b < batch; ++b)
    for (int64_t e = 0; e < sample.elbos; ++e) w[sample.elbo_t[b * sample.elbos + e] * batch + b] += 1.0 / batch;
  kl_.resize(all, 1);
  d_kl_.resize(all, 1);
  const nn::DiagGaussian prior{Rows(mean_, 0, batch), Rows(log_std_, 0, batch)};
  nn::GaussianKlToStandard(prior, Rows(kl_, 0, batch));
  const nn::DiagGaussian p{Rows(mean_, batch, rows), Rows(log_std_, batch, rows)};
  const nn::DiagGaussian q{Rows(mean_, 0, rows), Rows(log_std_, 0, rows)};
  nn::GaussianKl(p, q, Rows(kl_, batch, rows));
  double kl = 0.0;
  for (int64_t i = 0; i < all; ++i) {
    kl += w[i] * kl_(i, 0);
    d_kl_(i, 0) = static_cast<float>(config_.kl_weight * w[i]);
  }
  loss.kl = kl;
  nn::GaussianKlToStandardBackward(prior, Rows(d_kl_, 0, batch),
                                   {Rows(d_mean_, 0, batch), Rows(d_log_std_, 0, batch)});
  d_q_mean_.setZero(rows, latent);
  d_q_log_std_.setZero(rows, latent);
  nn::GaussianKlBackward(p, q, Rows(d_kl_, batch, rows),
                         {Rows(d_mean_, batch, rows), Rows(d_log_std_, batch, rows)},
                         {nn::View(d_q_mean_), nn::View(d_q_log_std_)});
  d_mean_.topRows(rows) += d_q_mean_;
  d_log_std_.topRows(rows) += d_q_log_std_;
}

// Decodes every (ELBO term, step) pair of the sample from its reparameterised latent.
void VaribadVae::Decode(const TrajectoryBatch& tb, const VaeSample& sample, VaeLoss& loss) {
  const int64_t batch = tb.batch, latent = config_.encoder.latent, e_n = sample.elbos;
  const int64_t d_n = sample.decodes, be = batch * e_n, bed = be * d_n, rows = tb.steps * batch;
  z_mean_.resize(be, latent);
  z_log_std_.resize(be, latent);
  z_.resize(be, latent);
  for (int64_t b = 0; b < batch; ++b)
    for (int64_t e = 0; e < e_n; ++e) {
      const int64_t src = sample.elbo_t[b * e_n + e] * batch + b;
      z_mean_.row(b * e_n + e) = mean_.row(src);
      z_log_std_.row(b * e_n + e) = log_std_.row(src);
    }
  const nn::DiagGaussian zg{nn::View(z_mean_), nn::View(z_log_std_)};
  nn::GaussianSample(zg, nn::View(sample.eps), nn::View(z_));
  // the decoder's inputs but z, once per step: [s_{j+1}, s_j, a_j] or [s_j, a_j]
  dec_x_.resize(rows, (config_.decode_state ? 1 : 2) * obs_dim_ + act_dim_);
  for (int64_t r = 0; r < rows; ++r) {
    float* dst = dec_x_.row(r).data();
    if (!config_.decode_state) dst = std::copy_n(tb.next_obs.data() + r * obs_dim_, obs_dim_, dst);
    dst = std::copy_n(tb.obs.data() + r * obs_dim_, obs_dim_, dst);
    std::copy_n(tb.action.data() + r * act_dim_, act_dim_, dst);
  }
  dec_step_.resize(bed);
  for (int64_t i = 0; i < bed; ++i) dec_step_[i] = sample.decode_j[i] * batch + i / (e_n * d_n);
  const nn::ConstMatrixView pred =
      decoder_->Forward(nn::View(z_), nn::View(dec_x_), dec_step_, d_n);
  const int64_t out = pred.cols;
  d_pred_.resize(bed, out);
  double rec = 0.0;
  for (int64_t i = 0; i < bed; ++i) {
    const int64_t row = dec_step_[i];
    const float* target = config_.decode_state ? tb.next_obs.data() + row * obs_dim_ : &tb.reward[row];
    for (int64_t k = 0; k < out; ++k) {
      const double err = double(pred.Row(i)[k]) - target[k];
      rec += err * err / (out * batch);
      d_pred_(i, k) = static_cast<float>(2.0 * err / (out * batch));
    }
  }
  loss.reconstruction = rec;
  d_z_.resize(be, latent);
  decoder_->Backward(nn::View(d_pred_), nn::View(d_z_));
  d_z_mean_.setZero(be, latent);
  d_z_log_std_.setZero(be, latent);
  nn::GaussianSampleBackward(zg, nn::View(sample.eps), nn::View(d_z_),
                             {nn::View(d_z_mean_), nn::View(d_z_log_std_)});
  for (int64_t b = 0; b < batch; ++b)
    for (int64_t e = 0; e < e_n; ++e) {
      const int64_t dst = sample.elbo_t[b * e_n + e] * batch + b;
      d_mean_.row(dst) += d_z_mean_.row(b * e_n + e);
      d_log_std_.row(dst) += d_z_log_std_.row(b * e_n + e);
    }
}

VaeLoss VaribadVae::LossAndGradients(const TrajectoryBatch& tb, const VaeSample& sample) {
  const int64_t steps = tb.steps, batch = tb.batch, rows = steps * batch, all = rows + batch;
  const int64_t latent = config_.encoder.latent;
  if (enc_cache_.gru.max_steps < steps || enc_cache_.gru.max_batch < batch)
    enc_cache_ = encoder_.MakeCache(steps, batch);
  params_.ZeroGrad();
  const nn::ConstMatrixView action = View(tb.action, act_dim_), reward = View(tb.reward, 1);
  const nn::ConstMatrixView next_obs = View(tb.next_obs, obs_dim_);
  encoder_.Forward(action, reward, next_obs, steps, enc_cache_);
  const nn::ConstMatrixView beliefs = encoder_.Beliefs(enc_cache_, steps, batch);
  mean_.resize(all, latent);
  log_std_.resize(all, latent);
  for (int64_t i = 0; i < all; ++i)
    for (int64_t k = 0; k < latent; ++k) {
      mean_(i, k) = beliefs.Row(i)[k];
      log_std_(i, k) = 0.5f * beliefs.Row(i)[latent + k];
    }
  d_mean_.setZero(all, latent);
  d_log_std_.setZero(all, latent);
  VaeLoss loss;
  Kl(steps, batch, sample, loss);
  Decode(tb, sample, loss);
  d_beliefs_.resize(all, 2 * latent);
  d_beliefs_.leftCols(latent) = d_mean_;
  d_beliefs_.rightCols(latent) = 0.5f * d_log_std_;
  encoder_.Backward(action, reward, next_obs, steps, nn::View(d_beliefs_), config_.tbptt,
                    enc_cache_);
  loss.total = loss.reconstruction + config_.kl_weight * loss.kl;
  return loss;
}

VaeLoss VaribadVae::Update(const VaribadBuffer& buffer, Rng& rng) {
  buffer.Sample(config_.batch, rng, batch_);
  const VaeSample sample = DrawSample(batch_.steps, batch_.batch, rng);
  const VaeLoss loss = LossAndGradients(batch_, sample);
  nn::ClipGradNorm(config_.max_grad_norm, params_);
  adam_->Step(params_);
  return loss;
}

}  // namespace apb::rl
