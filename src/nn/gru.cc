#include "nn/gru.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>

#include "nn/affine.h"
#include "nn/gemm.h"

namespace apb::nn {
namespace {

using Arr = Eigen::Map<Eigen::ArrayXf>;
using ConstArr = Eigen::Map<const Eigen::ArrayXf>;

// σ(x) = (1 + tanh(x / 2)) / 2 through Eigen's vectorised tanh (a scalar exp loop would cost
// as much as the recurrent GEMM at batch 400). Rows are always processed whole and alike, so
// the bits never depend on a split.
void SigmoidInPlace(Arr v) { v = 0.5f + 0.5f * (0.5f * v).tanh(); }

void CheckKeep(std::span<const float> keep, int64_t rows) {
  if (!keep.empty() && static_cast<int64_t>(keep.size()) != rows) {
    throw Error("nn: Gru keep mask has " + std::to_string(keep.size()) + " entries, expected " +
                std::to_string(rows) + " (steps x batch) or none");
  }
}

// dst (B x H) = keep ⊙ src row by row (keep empty: a copy).
void MaskedCopy(const float* src, std::span<const float> keep, int64_t batch, int64_t hidden,
                float* dst) {
  for (int64_t b = 0; b < batch; ++b) {
    const float k = keep.empty() ? 1.0f : keep[b];
    Arr(dst + b * hidden, hidden) = k * ConstArr(src + b * hidden, hidden);
  }
}

}  // namespace

Gru::Gru(ParamSet& params, const std::string& name, int64_t in_dim, int64_t hidden_dim, int group)
    : params_(&params), in_dim_(in_dim), hidden_(hidden_dim), group_(group) {
  if (in_dim <= 0 || hidden_dim <= 0) {
    throw Error("nn: Gru '" + name + "' needs positive in and hidden dims");
  }
  w_ih_ = params.AddTensor(name + ".weight_ih", {3 * hidden_dim, in_dim}, group);
  w_hh_ = params.AddTensor(name + ".weight_hh", {3 * hidden_dim, hidden_dim}, group);
  b_ih_ = params.AddTensor(name + ".bias_ih", {3 * hidden_dim}, group);
  b_hh_ = params.AddTensor(name + ".bias_hh", {3 * hidden_dim}, group);
}

GruCache Gru::MakeCache(int64_t max_steps, int64_t max_batch) const {
  GruCache c;
  c.max_steps = max_steps;
  c.max_batch = max_batch;
  const int64_t rows = max_steps * max_batch;
  c.gx.resize(rows, 3 * hidden_);
  c.gh.resize(rows, 3 * hidden_);
  c.gates.resize(rows, 3 * hidden_);
  c.h_prev.resize(rows, hidden_);
  c.h.resize(rows, hidden_);
  c.d_gx.resize(rows, 3 * hidden_);
  c.d_gh.resize(rows, 3 * hidden_);
  c.d_h.resize(max_batch, hidden_);
  return c;
}

void Gru::CheckCache(const GruCache& cache, int64_t steps, int64_t batch) const {
  if (steps < 1 || batch < 1 || steps > cache.max_steps || batch > cache.max_batch ||
      cache.h.cols() != hidden_) {
    throw Error("nn: Gru of " + std::to_string(steps) + " steps x " + std::to_string(batch) +
                " rows does not fit its cache (" + std::to_string(cache.max_steps) + " x " +
                std::to_string(cache.max_batch) + ", hidden " + std::to_string(cache.h.cols()) +
                ")");
  }
}

ConstMatrixView Gru::Output(const GruCache& cache, int64_t rows) const {
  return TopRows(cache.h, rows);
}

void Gru::StepRows(int64_t row0, int64_t batch, GruCache& cache) const {
  const int64_t h = hidden_, g3 = 3 * hidden_;
  const ParamSet& p = *params_;
  AffineForward(batch, h, g3, cache.h_prev.row(row0).data(), p.Value(w_hh_), p.Value(b_hh_),
                cache.gh.row(row0).data(), Exec::kParallel);
  for (int64_t i = row0; i < row0 + batch; ++i) {
    const float* gx = cache.gx.row(i).data();
    const float* gh = cache.gh.row(i).data();
    float* gate = cache.gates.row(i).data();
    Arr rz(gate, 2 * h);
    rz = ConstArr(gx, 2 * h) + ConstArr(gh, 2 * h);
    SigmoidInPlace(rz);
    Arr n(gate + 2 * h, h);
    n = (ConstArr(gx + 2 * h, h) + ConstArr(gate, h) * ConstArr(gh + 2 * h, h)).tanh();
    const ConstArr z(gate + h, h), hp(cache.h_prev.row(i).data(), h);
    Arr(cache.h.row(i).data(), h) = n + z * (hp - n);
  }
}

void Gru::Forward(ConstMatrixView x, int64_t steps, ConstMatrixView h0, std::span<const float> keep,
                  GruCache& cache) const {
  const int64_t batch = h0.rows;
  CheckCache(cache, steps, batch);
  CheckShape("Gru x", x, steps * batch, in_dim_);
  CheckShape("Gru h0", h0, batch, hidden_);
  CheckKeep(keep, steps * batch);
  const ParamSet& p = *params_;
  AffineForward(steps * batch, in_dim_, 3 * hidden_, x.data, p.Value(w_ih_), p.Value(b_ih_),
                cache.gx.data(), Exec::kParallel);
  for (int64_t t = 0; t < steps; ++t) {
    const float* prev = t == 0 ? h0.data : cache.h.row((t - 1) * batch).data();
    MaskedCopy(prev, keep.empty() ? keep : keep.subspan(t * batch, batch), batch, hidden_,
               cache.h_prev.row(t * batch).data());
    StepRows(t * batch, batch, cache);
  }
}

void Gru::Step(ConstMatrixView x, std::span<const float> keep, MatrixView h,
               GruCache& cache) const {
  const int64_t batch = h.rows;
  CheckCache(cache, 1, batch);
  CheckShape("Gru step x", x, batch, in_dim_);
  CheckShape("Gru step h", h, batch, hidden_);
  CheckKeep(keep, batch);
  const ParamSet& p = *params_;
  AffineForward(batch, in_dim_, 3 * hidden_, x.data, p.Value(w_ih_), p.Value(b_ih_),
                cache.gx.data(), Exec::kParallel);
  MaskedCopy(h.data, keep, batch, hidden_, cache.h_prev.data());
  StepRows(0, batch, cache);
  Eigen::Map<RowMatrix>(h.data, batch, hidden_) = cache.h.topRows(batch);
}

void Gru::Backward(ConstMatrixView x, int64_t steps, ConstMatrixView d_out,
                   std::span<const float> keep, int64_t truncate, GruCache& cache, float scale,
                   bool param_grads, MatrixView* d_x, MatrixView* d_h0) {
  const int64_t batch = x.rows / std::max<int64_t>(steps, 1);
  CheckCache(cache, steps, batch);
  CheckShape("Gru x", x, steps * batch, in_dim_);
  CheckShape("Gru d_out", d_out, steps * batch, hidden_);
  CheckKeep(keep, steps * batch);
  if (d_x != nullptr) CheckShape("Gru d_x", *d_x, steps * batch, in_dim_);
  if (d_h0 != nullptr) CheckShape("Gru d_h0", *d_h0, batch, hidden_);
  if (truncate < 0) throw Error("nn: Gru truncate must be >= 0, got " + std::to_string(truncate));
  const int64_t h = hidden_, g3 = 3 * hidden_;
  float* d_h = cache.d_h.data();  // (B x H): gradient w.r.t. the state entering step t + 1
  cache.d_h.topRows(batch).setZero();
  for (int64_t t = steps - 1; t >= 0; --t) {
    for (int64_t b = 0; b < batch; ++b) {
      const int64_t i = t * batch + b;
      const float* gate = cache.gates.row(i).data();
      const ConstArr r(gate, h), z(gate + h, h), n(gate + 2 * h, h);
      const ConstArr hp(cache.h_prev.row(i).data(), h), ghn(cache.gh.row(i).data() + 2 * h, h);
      Arr dh(d_h + b * h, h);
      dh += ConstArr(d_out.Row(i), h);
      float* dgx = cache.d_gx.row(i).data();
      float* dgh = cache.d_gh.row(i).data();
      Arr d_n(dgx + 2 * h, h), d_z(dgx + h, h), d_r(dgx, h);
      d_n = dh * (1.0f - z) * (1.0f - n * n);
      d_z = dh * (hp - n) * z * (1.0f - z);
      d_r = d_n * ghn * r * (1.0f - r);
      Arr(dgh, 2 * h) = ConstArr(dgx, 2 * h);
      Arr(dgh + 2 * h, h) = d_n * r;
      dh = dh * z;  // the direct path h' = ... + z ⊙ h_prev
    }
    // d h_prev += d_gh W_hh (B x 3H)(3H x H)
    Gemm(Trans::kNo, Trans::kNo, batch, h, g3, 1.0f, cache.d_gh.row(t * batch).data(), g3,
         params_->Value(w_hh_), h, 1.0f, d_h, h, Exec::kParallel);
    std::span<const float> k = keep.empty() ? keep : keep.subspan(t * batch, batch);
    if (t == 0) {
      if (d_h0 != nullptr) MaskedCopy(d_h, k, batch, h, d_h0->data);
    } else if (truncate > 0 && t % truncate == 0) {
      cache.d_h.topRows(batch).setZero();  // the state was detached here
    } else {
      MaskedCopy(d_h, k, batch, h, d_h);
    }
  }
  const bool weights = param_grads && !params_->frozen(group_);
  ParamSet& p = *params_;
  AffineBackward(steps * batch, in_dim_, g3, x.data, p.Value(w_ih_), cache.d_gx.data(), scale,
                 d_x != nullptr ? d_x->data : nullptr, weights ? p.Grad(w_ih_) : nullptr,
                 weights ? p.Grad(b_ih_) : nullptr, Exec::kParallel);
  if (weights) {
    AffineBackward(steps * batch, h, g3, cache.h_prev.data(), p.Value(w_hh_), cache.d_gh.data(),
                   scale, nullptr, p.Grad(w_hh_), p.Grad(b_hh_), Exec::kParallel);
  }
}

void Gru::InitPyTorchDefault(Rng& rng) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(hidden_));
  for (int tensor : {w_ih_, w_hh_, b_ih_, b_hh_}) {
    const int64_t size = params_->tensors()[tensor].size;
    float* v = params_->Value(tensor);
    for (int64_t i = 0; i < size; ++i) v[i] = static_cast<float>(rng.Uniform(-bound, bound));
  }
}

void Gru::InitOrthogonal(Rng& rng) {
  InitOrthogonalMatrix(3 * hidden_, in_dim_, 1.0f, rng, params_->Value(w_ih_));
  InitOrthogonalMatrix(3 * hidden_, hidden_, 1.0f, rng, params_->Value(w_hh_));
  for (int tensor : {b_ih_, b_hh_}) {
    std::fill_n(params_->Value(tensor), 3 * hidden_, 0.0f);
  }
}

void InitOrthogonalMatrix(int64_t rows, int64_t cols, float gain, Rng& rng, float* w) {
  const bool wide = rows < cols;
  const int64_t m = wide ? cols : rows, n = wide ? rows : cols;  // m >= n
  Eigen::MatrixXd a(m, n);
  for (int64_t i = 0; i < m; ++i)
    for (int64_t j = 0; j < n; ++j) a(i, j) = rng.Normal();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(m, n);
  for (int64_t j = 0; j < n; ++j) {
    if (qr.matrixQR()(j, j) < 0) q.col(j) = -q.col(j);
  }
  for (int64_t i = 0; i < rows; ++i)
    for (int64_t j = 0; j < cols; ++j)
      w[i * cols + j] = static_cast<float>(gain * (wide ? q(j, i) : q(i, j)));
}

}  // namespace apb::nn
