#include "rl/algos/maml_policy.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"
#include "nn/gemm.h"
#include "rl/algos/network_dims.h"

namespace apb::rl {
namespace {

using nn::Exec;
using nn::Gemm;
using nn::Trans;

constexpr double kHalfLog2Pi = 0.91893853320467274178;  // log(2 pi) / 2

void Fit(nn::RowMatrix& m, int64_t rows, int64_t cols) {
  if (m.rows() != rows || m.cols() != cols) m.setZero(rows, cols);
}

// y (n x out) = x (n x in) w^T (+ beta y).
void XWt(int64_t n, int64_t in, int64_t out, const float* x, const float* w, float beta,
         float* y) {
  Gemm(Trans::kNo, Trans::kYes, n, out, in, 1.0f, x, in, w, in, beta, y, out, Exec::kSerial);
}
// y (n x in) = d (n x out) w (out x in) (+ beta y).
void DW(int64_t n, int64_t in, int64_t out, const float* d, const float* w, float beta,
        float* y) {
  Gemm(Trans::kNo, Trans::kNo, n, in, out, 1.0f, d, out, w, in, beta, y, in, Exec::kSerial);
}
// g (out x in) += d^T (out x n) x (n x in).
void AddDtX(int64_t n, int64_t in, int64_t out, const float* d, const float* x, float* g) {
  Gemm(Trans::kYes, Trans::kNo, out, in, n, 1.0f, d, out, x, in, 1.0f, g, in, Exec::kSerial);
}
// g (cols) += column sums of m (n x stride) over columns [c0, c0 + cols), in double.
void AddColSums(int64_t n, int64_t stride, int64_t c0, int64_t cols, const float* m, float* g) {
  for (int64_t j = 0; j < cols; ++j) {
    double s = 0.0;
    for (int64_t r = 0; r < n; ++r) s += m[r * stride + c0 + j];
    g[j] = static_cast<float>(g[j] + s);
  }
}
void AddBias(int64_t n, int64_t out, const float* b, float* y) {
  for (int64_t r = 0; r < n; ++r)
    for (int64_t j = 0; j < out; ++j) y[r * out + j] += b[j];
}

}  // namespace

MamlPolicy::MamlPolicy(const MamlPolicyShape& shape) : shape_(shape) {
  if (shape_.obs_dim < 1 || shape_.act_dim < 1 || shape_.context_dim < 0)
    throw Error("maml policy: obs_dim and act_dim must be >= 1 and context_dim >= 0");
  if (shape_.activation != nn::Activation::kTanh && shape_.activation != nn::Activation::kRelu)
    throw Error("maml policy: the hidden activation must be tanh or relu (the R-op knows these)");
  dims_ = MlpDims(shape_.obs_dim + shape_.context_dim, shape_.hidden, shape_.act_dim);
  if (dims_.size() > 64) throw Error("maml policy: at most 63 hidden layers (SlabBlocks' bits)");
  mean_ = std::make_unique<nn::Mlp>(params_, "mean", 1, dims_, shape_.activation,
                                    nn::Activation::kNone, params_.AddGroup("mean"));
  log_std_ = std::make_unique<nn::LogStdParam>(params_, "log_std", 1, shape_.act_dim);
  if (shape_.context_dim > 0)
    context_tensor_ = params_.AddTensor("context", {shape_.context_dim}, params_.AddGroup("context"));
  params_.Allocate();
  const auto& t = params_.tensors();
  for (int l = 0; l + 1 < static_cast<int>(dims_.size()); ++l) {
    const std::string name = "mean." + std::to_string(l);
    weight_off_.push_back(t[params_.FindTensor(name + ".weight")].offset);
    bias_off_.push_back(t[params_.FindTensor(name + ".bias")].offset);
  }
  log_std_off_ = t[log_std_->tensor()].offset;
  if (context_tensor_ >= 0) context_off_ = t[context_tensor_].offset;
}

void MamlPolicy::Init(Rng& rng, float init_std) {
  std::span<float> x = params_.values();
  std::fill(x.begin(), x.end(), 0.0f);
  for (size_t l = 0; l + 1 < dims_.size(); ++l) {
    const double bound = std::sqrt(6.0 / static_cast<double>(dims_[l] + dims_[l + 1]));
    float* w = x.data() + weight_off_[l];
    for (int64_t i = 0; i < dims_[l] * dims_[l + 1]; ++i)
      w[i] = static_cast<float>(rng.Uniform(-bound, bound));
  }
  log_std_->Init(init_std);
}

std::vector<float> MamlPolicy::Mask(std::initializer_list<PolicyPart> parts) const {
  auto has = [&](PolicyPart p) { return std::find(parts.begin(), parts.end(), p) != parts.end(); };
  std::vector<float> mask(params_.size(), 0.0f);
  const std::string head = "mean." + std::to_string(dims_.size() - 2) + ".";
  for (const nn::TensorInfo& t : params_.tensors()) {
    PolicyPart part = PolicyPart::kBody;
    if (t.name == "log_std") part = PolicyPart::kLogStd;
    else if (t.name == "context") part = PolicyPart::kContext;
    else if (t.name.rfind(head, 0) == 0) part = PolicyPart::kHead;
    if (has(part)) std::fill_n(mask.begin() + t.offset, t.size, 1.0f);
  }
  return mask;
}

nn::ConstMatrixView MamlPolicy::LogStd(std::span<const float> x) const {
  return {x.data() + log_std_off_, 1, shape_.act_dim};
}

nn::ConstMatrixView MamlPolicy::Mean(const MamlPolicyWorkspace& ws) const {
  return nn::View(ws.point.h.back());
}

void MamlPolicy::FitPoint(int64_t n, bool with_dh, MamlPolicyPoint& p) const {
  const int layers = static_cast<int>(dims_.size()) - 1;
  Fit(p.in, n, dims_[0]);
  p.h.resize(layers);
  p.dh.resize(with_dh ? layers : 0);
  for (int l = 0; l < layers; ++l) {
    Fit(p.h[l], n, dims_[l + 1]);
    if (with_dh) Fit(p.dh[l], n, dims_[l + 1]);
  }
  p.dh_serves = {};
}

void MamlPolicy::FitScratch(int64_t n, MamlPolicyWorkspace& ws) const {
  const int layers = static_cast<int>(dims_.size()) - 1;
  const int64_t widest = *std::max_element(dims_.begin(), dims_.end());
  Fit(ws.r_in, n, dims_[0]);
  ws.rh.resize(layers);
  ws.rdh.resize(layers);
  ws.dh.resize(layers);
  for (int l = 0; l < layers; ++l) {
    Fit(ws.rh[l], n, dims_[l + 1]);
    Fit(ws.rdh[l], n, dims_[l + 1]);
    Fit(ws.dh[l], n, dims_[l + 1]);
  }
  Fit(ws.delta, n, widest);
  Fit(ws.rdelta, n, widest);
  Fit(ws.dx, n, widest);
  Fit(ws.rdx, n, widest);
}

void MamlPolicy::CheckSizes(std::span<const float> x, std::span<const float> v,
                            std::span<const float> out, const char* what) const {
  if (static_cast<int64_t>(x.size()) != size() || static_cast<int64_t>(v.size()) != size() ||
      static_cast<int64_t>(out.size()) != size())
    throw Error(std::string("maml policy: ") + what + "'s x, v or output is not " +
                std::to_string(size()) + " floats (the slab)");
}

void MamlPolicy::ForwardInto(std::span<const float> x, nn::ConstMatrixView obs, bool with_dh,
                             MamlPolicyPoint& p) const {
  if (static_cast<int64_t>(x.size()) != size())
    throw Error("maml policy: a parameter vector of " + std::to_string(x.size()) +
                " floats for a slab of " + std::to_string(size()));
  nn::CheckShape("maml policy obs", obs, obs.rows, shape_.obs_dim);
  const int64_t n = obs.rows;
  FitPoint(n, with_dh, p);
  const int ds = shape_.obs_dim, k = shape_.context_dim;
  for (int64_t r = 0; r < n; ++r) {
    float* row = p.in.data() + r * (ds + k);
    std::copy_n(obs.Row(r), ds, row);
    if (k > 0) std::copy_n(x.data() + context_off_, k, row + ds);
  }
  const int layers = static_cast<int>(dims_.size()) - 1;
  for (int l = 0; l < layers; ++l) {
    const float* in = l == 0 ? p.in.data() : p.h[l - 1].data();
    float* out = p.h[l].data();
    XWt(n, dims_[l], dims_[l + 1], in, W(x, l), 0.0f, out);
    AddBias(n, dims_[l + 1], B(x, l), out);
    if (l + 1 < layers) nn::ActivationForward(shape_.activation, n * dims_[l + 1], out);
  }
}

void MamlPolicy::Forward(std::span<const float> x, nn::ConstMatrixView obs,
                         MamlPolicyWorkspace& ws) const {
  ForwardInto(x, obs, true, ws.point);
}

SlabBlocks MamlPolicy::NonzeroBlocks(std::span<const float> v) const {
  const int layers = static_cast<int>(dims_.size()) - 1;
  SlabBlocks b;
  b.context = shape_.context_dim > 0;
  if (v.empty()) {
    b.layers = (uint64_t{1} << layers) - 1;
    return b;
  }
  auto any = [&](int64_t off, int64_t n) {
    return std::any_of(v.begin() + off, v.begin() + off + n, [](float e) { return e != 0.0f; });
  };
  for (int l = 0; l < layers; ++l)
    if (any(weight_off_[l], dims_[l] * dims_[l + 1]) || any(bias_off_[l], dims_[l + 1]))
      b.layers |= uint64_t{1} << l;
  b.context = b.context && any(context_off_, shape_.context_dim);
  return b;
}

double MamlPolicy::PgPass(std::span<const float> x, const PgBatch& b, const SlabBlocks& serves,
                          MamlPolicyWorkspace& ws, MamlPolicyPoint& p,
                          std::span<float> grad) const {
  ForwardInto(x, b.obs, true, p);
  nn::CheckShape("maml policy action", b.action, b.obs.rows, shape_.act_dim);
  if (static_cast<int64_t>(b.weight.size()) != b.obs.rows)
    throw Error("maml policy: a policy-gradient batch's weights are not one per row");
  const int64_t n = b.obs.rows;
  const int da = shape_.act_dim;
  const float* mu = p.h.back().data();
  const float* ls = x.data() + log_std_off_;
  float* dmu = p.dh.back().data();
  std::vector<double> d_ls(da, 0.0);
  double loss = 0.0;
  for (int64_t r = 0; r < n; ++r) {
    const double w = b.weight[r];
    for (int j = 0; j < da; ++j) {
      const double d = double(b.action.Row(r)[j]) - mu[r * da + j];
      const double e2 = std::exp(-2.0 * ls[j]);
      dmu[r * da + j] = static_cast<float>(-w * d * e2);
      d_ls[j] -= w * (d * d * e2 - 1.0);
      loss -= w * (-0.5 * d * d * e2 - ls[j] - kHalfLog2Pi);
    }
  }
  std::fill(grad.begin(), grad.end(), 0.0f);
  p.dh_serves = serves;
  PlainBackward(x, p, p.dh, serves, ws, grad);
  if (!grad.empty())
    for (int j = 0; j < da; ++j) grad[log_std_off_ + j] = static_cast<float>(d_ls[j]);
  return loss;
}

void MamlPolicy::PlainBackward(std::span<const float> x, const MamlPolicyPoint& p,
                               std::vector<nn::RowMatrix>& dh, const SlabBlocks& wanted,
                               MamlPolicyWorkspace& ws, std::span<float> grad) const {
  const int64_t n = p.in.rows();
  const int layers = static_cast<int>(dims_.size()) - 1;
  const int ds = shape_.obs_dim, k = shape_.context_dim;
  FitScratch(n, ws);
  for (int l = layers - 1; l >= 0; --l) {
    // a block below layer l is wanted: a lower layer, or φ
    const bool wanted_below = wanted.context || (wanted.layers & ((uint64_t{1} << l) - 1)) != 0;
    if (!wanted.Layer(l) && !wanted_below) break;
    const int64_t in_d = dims_[l], out = dims_[l + 1];
    const float* delta = dh[l].data();
    if (l + 1 < layers) {
      nn::ActivationBackward(shape_.activation, n * out, p.h[l].data(), dh[l].data(),
                             ws.delta.data());
      delta = ws.delta.data();
    }
    const float* in = l == 0 ? p.in.data() : p.h[l - 1].data();
    if (wanted.Layer(l) && !grad.empty()) {
      AddDtX(n, in_d, out, delta, in, grad.data() + weight_off_[l]);
      AddColSums(n, out, 0, out, delta, grad.data() + bias_off_[l]);
    }
    if (wanted_below) {
      float* dx = l > 0 ? dh[l - 1].data() : ws.dx.data();
      DW(n, in_d, out, delta, W(x, l), 0.0f, dx);
      if (l == 0 && !grad.empty())  // φ's gradient: the input gradient on its columns
        AddColSums(n, in_d, ds, k, dx, grad.data() + context_off_);
    }
  }
}

void MamlPolicy::ForwardR(const MamlPolicyPoint& p, std::span<const float> x,
                          std::span<const float> v, const SlabBlocks& v_blocks,
                          MamlPolicyWorkspace& ws) const {
  const int64_t n = p.in.rows();
  const int layers = static_cast<int>(dims_.size()) - 1;
  const int ds = shape_.obs_dim, k = shape_.context_dim;
  FitScratch(n, ws);
  ws.r_in_live = v_blocks.context;
  if (ws.r_in_live) {
    for (int64_t r = 0; r < n; ++r) {
      float* row = ws.r_in.data() + r * (ds + k);
      std::fill_n(row, ds, 0.0f);
      std::copy_n(v.data() + context_off_, k, row + ds);
    }
  }
  ws.rh_live = 0;
  for (int l = 0; l < layers; ++l) {
    const float* in = l == 0 ? p.in.data() : p.h[l - 1].data();
    const float* r_in = l == 0 ? ws.r_in.data() : ws.rh[l - 1].data();
    const bool own = v_blocks.Layer(l), from_below = ws.RLive(l - 1);
    float* rz = ws.rh[l].data();
    if (!own && !from_below) {  // V = 0, c = 0 and R(h) = 0: R(z) = 0
      std::fill_n(rz, n * dims_[l + 1], 0.0f);
      continue;
    }
    ws.rh_live |= uint64_t{1} << l;
    if (own) {  // V h + c
      XWt(n, dims_[l], dims_[l + 1], in, W(v, l), 0.0f, rz);
      AddBias(n, dims_[l + 1], B(v, l), rz);
    }
    if (from_below)  // + W R(h)
      XWt(n, dims_[l], dims_[l + 1], r_in, W(x, l), own ? 1.0f : 0.0f, rz);
    if (l + 1 < layers)  // R(h) = act'(z) R(z), in place
      nn::ActivationBackward(shape_.activation, n * dims_[l + 1], p.h[l].data(), rz, rz);
  }
}

// R(δ) = act'(z) R(dh) + act''(z) R(z) dh   (tanh: act'' R(z) = -2 h R(h); relu: 0),
// R(dW) = R(δ)ᵀ x + δᵀ R(x),  R(dh_prev) = R(δ) W + δ V.
void MamlPolicy::BackwardR(const MamlPolicyPoint& p, std::span<const float> x,
                           std::span<const float> v, const SlabBlocks& v_blocks,
                           const SlabBlocks& wanted, MamlPolicyWorkspace& ws,
                           std::span<float> hv) const {
  const int64_t n = p.in.rows();
  const int layers = static_cast<int>(dims_.size()) - 1;
  const int ds = shape_.obs_dim, k = shape_.context_dim;
  for (int l = layers - 1; l >= 0; --l) {
    const bool wanted_below = wanted.context || (wanted.layers & ((uint64_t{1} << l) - 1)) != 0;
    if (!wanted.Layer(l) && !wanted_below) break;
    const int64_t in_d = dims_[l], out = dims_[l + 1], count = n * out;
    const float *delta = p.dh[l].data(), *rdelta = ws.rdh[l].data();
    if (l + 1 < layers) {
      const float *h = p.h[l].data(), *rh = ws.rh[l].data(), *dh = p.dh[l].data(),
                  *rdh = ws.rdh[l].data();
      nn::ActivationBackward(shape_.activation, count, h, dh, ws.delta.data());
      delta = ws.delta.data();
      float* rd = ws.rdelta.data();
      if (shape_.activation == nn::Activation::kTanh) {
        for (int64_t i = 0; i < count; ++i)
          rd[i] = (1.0f - h[i] * h[i]) * rdh[i] - 2.0f * h[i] * rh[i] * dh[i];
      } else {
        for (int64_t i = 0; i < count; ++i) rd[i] = h[i] > 0.0f ? rdh[i] : 0.0f;
      }
      rdelta = rd;
    }
    const float* in = l == 0 ? p.in.data() : p.h[l - 1].data();
    const float* r_in = l == 0 ? ws.r_in.data() : ws.rh[l - 1].data();
    if (wanted.Layer(l)) {
      AddDtX(n, in_d, out, rdelta, in, hv.data() + weight_off_[l]);
      if (ws.RLive(l - 1)) AddDtX(n, in_d, out, delta, r_in, hv.data() + weight_off_[l]);
      AddColSums(n, out, 0, out, rdelta, hv.data() + bias_off_[l]);
    }
    if (wanted_below) {
      float* rdx = l > 0 ? ws.rdh[l - 1].data() : ws.rdx.data();
      DW(n, in_d, out, rdelta, W(x, l), 0.0f, rdx);
      if (v_blocks.Layer(l)) DW(n, in_d, out, delta, W(v, l), 1.0f, rdx);
      if (l == 0) AddColSums(n, in_d, ds, k, rdx, hv.data() + context_off_);  // φ's
    }
  }
}

void MamlPolicy::LogProb(std::span<const float> x, nn::ConstMatrixView obs,
                         nn::ConstMatrixView action, MamlPolicyWorkspace& ws,
                         std::span<float> log_prob) const {
  Forward(x, obs, ws);
  nn::CheckShape("maml policy action", action, obs.rows, shape_.act_dim);
  const float* mu = ws.point.h.back().data();
  const float* ls = x.data() + log_std_off_;
  const int da = shape_.act_dim;
  for (int64_t r = 0; r < obs.rows; ++r) {
    double sum = 0.0;
    for (int j = 0; j < da; ++j) {
      const double z = (double(action.Row(r)[j]) - mu[r * da + j]) * std::exp(-double(ls[j]));
      sum += -0.5 * z * z - ls[j] - kHalfLog2Pi;
    }
    log_prob[r] = static_cast<float>(sum);
  }
}

double MamlPolicy::PgGradient(std::span<const float> x, const PgBatch& b,
                              MamlPolicyWorkspace& ws, std::span<float> grad,
                              std::span<const float> wanted) const {
  if (static_cast<int64_t>(grad.size()) != size())
    throw Error("maml policy: PgGradient's grad is not " + std::to_string(size()) + " floats");
  return PgPass(x, b, NonzeroBlocks(wanted), ws, ws.point, grad);
}

void MamlPolicy::PreparePgPoint(std::span<const float> x, const PgBatch& b,
                                MamlPolicyWorkspace& ws, MamlPolicyPoint& point) const {
  PgPass(x, b, NonzeroBlocks({}), ws, point, {});
}

void MamlPolicy::PrepareFisherPoint(std::span<const float> x, nn::ConstMatrixView obs,
                                    MamlPolicyPoint& point) const {
  ForwardInto(x, obs, false, point);
}

void MamlPolicy::PgHessianVector(std::span<const float> x, const PgBatch& b,
                                 std::span<const float> v, MamlPolicyWorkspace& ws,
                                 std::span<float> hv, std::span<const float> wanted) const {
  PgPass(x, b, NonzeroBlocks(wanted), ws, ws.point, {});
  PgHessianVector(ws.point, x, b, v, ws, hv, wanted);
}

void MamlPolicy::PgHessianVector(const MamlPolicyPoint& point, std::span<const float> x,
                                 const PgBatch& b, std::span<const float> v,
                                 MamlPolicyWorkspace& ws, std::span<float> hv,
                                 std::span<const float> wanted) const {
  CheckSizes(x, v, hv, "PgHessianVector");
  const SlabBlocks want = NonzeroBlocks(wanted);
  if (point.dh.empty() || point.in.rows() != b.obs.rows || !point.dh_serves.Covers(want))
    throw Error("maml policy: a Hessian-vector product at a point not prepared for it "
                "(PreparePgPoint, on the same rows)");
  const SlabBlocks v_blocks = NonzeroBlocks(v);
  ForwardR(point, x, v, v_blocks, ws);
  const int64_t n = b.obs.rows;
  const int da = shape_.act_dim;
  const float *mu = point.h.back().data(), *rmu = ws.rh.back().data();
  const float *ls = x.data() + log_std_off_, *rls = v.data() + log_std_off_;
  float* rdmu = ws.rdh.back().data();
  std::vector<double> r_ls(da, 0.0);
  for (int64_t r = 0; r < n; ++r) {
    const double w = b.weight[r];
    for (int j = 0; j < da; ++j) {
      const int64_t i = r * da + j;
      const double d = double(b.action.Row(r)[j]) - mu[i];
      const double e2 = std::exp(-2.0 * ls[j]);
      rdmu[i] = static_cast<float>(w * e2 * (rmu[i] + 2.0 * d * rls[j]));
      r_ls[j] += 2.0 * w * e2 * (d * rmu[i] + d * d * rls[j]);
    }
  }
  std::fill(hv.begin(), hv.end(), 0.0f);
  BackwardR(point, x, v, v_blocks, want, ws, hv);
  for (int j = 0; j < da; ++j) hv[log_std_off_ + j] = static_cast<float>(r_ls[j]);
}

void MamlPolicy::FisherVector(std::span<const float> x, nn::ConstMatrixView obs,
                              std::span<const float> v, MamlPolicyWorkspace& ws,
                              std::span<float> fv) const {
  ForwardInto(x, obs, true, ws.point);
  FisherVector(ws.point, x, v, ws, fv);
}

void MamlPolicy::FisherVector(const MamlPolicyPoint& point, std::span<const float> x,
                              std::span<const float> v, MamlPolicyWorkspace& ws,
                              std::span<float> fv) const {
  CheckSizes(x, v, fv, "FisherVector");
  ForwardR(point, x, v, NonzeroBlocks(v), ws);
  const int64_t n = point.in.rows();
  const int da = shape_.act_dim;
  const float *rmu = ws.rh.back().data(), *ls = x.data() + log_std_off_;
  float* dmu = ws.dh.back().data();
  for (int64_t r = 0; r < n; ++r)
    for (int j = 0; j < da; ++j)
      dmu[r * da + j] = static_cast<float>(std::exp(-2.0 * ls[j]) * rmu[r * da + j] / n);
  std::fill(fv.begin(), fv.end(), 0.0f);
  PlainBackward(x, point, ws.dh, NonzeroBlocks({}), ws, fv);
  for (int j = 0; j < da; ++j) fv[log_std_off_ + j] = 2.0f * v[log_std_off_ + j];
}

}  // namespace apb::rl
