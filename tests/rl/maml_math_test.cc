// The maths of the MAML family against independent references: the policy's gradient,
// Hessian-vector product and Fisher product against a double-precision reference of the same
// loss evaluated with hyper-dual numbers (exact first and second derivatives); the
// meta-gradient through the inner step against central differences of the post-adaptation
// objective; the linear baseline against a direct least-squares solve; CG and the TRPO step.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <string>
#include <vector>

#include "common/error.h"
#include "common/rng.h"
#include "rl/algos/maml_inner.h"
#include "rl/algos/maml_policy.h"
#include "rl/linear_baseline.h"
#include "rl/trpo.h"

namespace apb::rl {
namespace {

// a + b ε1 + c ε2 + d ε1ε2 with ε1² = ε2² = 0: b and c carry first derivatives, d the mixed
// second derivative.
struct Hd {
  double a = 0, b = 0, c = 0, d = 0;
  Hd() = default;
  Hd(double v) : a(v) {}  // NOLINT: constants
  Hd(double a_, double b_, double c_, double d_) : a(a_), b(b_), c(c_), d(d_) {}
};
Hd operator+(Hd x, Hd y) { return {x.a + y.a, x.b + y.b, x.c + y.c, x.d + y.d}; }
Hd operator-(Hd x, Hd y) { return {x.a - y.a, x.b - y.b, x.c - y.c, x.d - y.d}; }
Hd operator*(Hd x, Hd y) {
  return {x.a * y.a, x.a * y.b + x.b * y.a, x.a * y.c + x.c * y.a,
          x.a * y.d + x.b * y.c + x.c * y.b + x.d * y.a};
}
// f(x) from f(a), f'(a), f''(a).
Hd Apply(Hd x, double f, double f1, double f2) {
  return {f, f1 * x.b, f1 * x.c, f1 * x.d + f2 * x.b * x.c};
}
Hd Tanh(Hd x) {
  const double t = std::tanh(x.a);
  return Apply(x, t, 1 - t * t, -2 * t * (1 - t * t));
}
Hd Relu(Hd x) { return x.a > 0 ? x : Hd(0.0); }
Hd Exp(Hd x) {
  const double e = std::exp(x.a);
  return Apply(x, e, e, e);
}
double Tanh(double x) { return std::tanh(x); }
double Relu(double x) { return x > 0 ? x : 0.0; }
double Exp(double x) { return std::exp(x); }

struct Data {
  nn::RowMatrix obs, act;  // (n x .)
  std::vector<float> w;    // (n)
  PgBatch Batch() const { return {nn::View(obs), nn::View(act), w}; }
};

Data MakeData(int n, int ds, int da, uint64_t seed) {
  Rng rng(seed, 1);
  Data d;
  d.obs.resize(n, ds);
  d.act.resize(n, da);
  for (int64_t i = 0; i < d.obs.size(); ++i) d.obs.data()[i] = static_cast<float>(rng.Normal());
  for (int64_t i = 0; i < d.act.size(); ++i) d.act.data()[i] = static_cast<float>(rng.Normal());
  for (int i = 0; i < n; ++i) d.w.push_back(static_cast<float>(rng.Normal() / n));
  return d;
}

// The reference: the policy's mean and log-std from the slab by tensor name, in type T.
template <class T>
struct Ref {
  const MamlPolicy& p;
  const nn::ParamSet& ps() const { return p.params(); }
  int64_t Off(const std::string& name) const {
    return ps().tensors()[ps().FindTensor(name)].offset;
  }
  std::vector<T> MeanRow(const std::vector<T>& x, const float* s) const {
    const MamlPolicyShape& sh = p.shape();
    std::vector<T> h(s, s + sh.obs_dim);
    for (int j = 0; j < sh.context_dim; ++j) h.push_back(x[Off("context") + j]);
    const int layers = static_cast<int>(sh.hidden.size()) + 1;
    for (int l = 0; l < layers; ++l) {
      const std::string name = "mean." + std::to_string(l);
      const int64_t wo = Off(name + ".weight"), bo = Off(name + ".bias");
      const int64_t out = l + 1 < layers ? sh.hidden[l] : sh.act_dim, in = h.size();
      std::vector<T> z(out);
      for (int64_t o = 0; o < out; ++o) {
        T acc = x[bo + o];
        for (int64_t i = 0; i < in; ++i) acc = acc + x[wo + o * in + i] * h[i];
        if (l + 1 < layers) {
          acc = sh.activation == nn::Activation::kTanh ? Tanh(acc) : Relu(acc);
        }
        z[o] = acc;
      }
      h = z;
    }
    return h;
  }
  // -Σ w log π_x(a|s)
  T PgLoss(const std::vector<T>& x, const Data& d) const {
    const int da = p.shape().act_dim;
    T loss = 0.0;
    for (int64_t r = 0; r < d.obs.rows(); ++r) {
      const std::vector<T> mu = MeanRow(x, d.obs.data() + r * d.obs.cols());
      for (int j = 0; j < da; ++j) {
        const T ls = x[Off("log_std") + j];
        const T diff = T(d.act(r, j)) - mu[j];
        const T lp = T(-0.5) * diff * diff * Exp(T(-2.0) * ls) - ls - T(0.91893853320467274178);
        loss = loss - T(d.w[r]) * lp;
      }
    }
    return loss;
  }
  // mean_r KL(π_x0(s_r) ‖ π_y(s_r))
  T Kl(const std::vector<double>& x0, const std::vector<T>& y, const Data& d) const {
    const int da = p.shape().act_dim;
    const Ref<double> ref0{p};
    T kl = 0.0;
    for (int64_t r = 0; r < d.obs.rows(); ++r) {
      const float* s = d.obs.data() + r * d.obs.cols();
      const std::vector<double> m0 = ref0.MeanRow(x0, s);
      const std::vector<T> m1 = MeanRow(y, s);
      for (int j = 0; j < da; ++j) {
        const double l0 = x0[Off("log_std") + j];
        const T l1 = y[Off("log_std") + j];
        const T diff = T(m0[j]) - m1[j];
        kl = kl + l1 - T(l0) + (T(std::exp(2 * l0)) + diff * diff) * T(0.5) * Exp(T(-2.0) * l1) -
             T(0.5);
      }
    }
    return kl * T(1.0 / d.obs.rows());
  }
};

std::vector<double> ToDouble(std::span<const float> x) { return {x.begin(), x.end()}; }

// Exact H v of f at x by hyper-duals: row i of H is d(f) with ε1 on x_i, ε2 along v.
template <class F>
std::vector<double> HdHessianVector(const F& f, const std::vector<double>& x,
                                    const std::vector<double>& v) {
  std::vector<double> hv(x.size());
  std::vector<Hd> xh(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    for (size_t j = 0; j < x.size(); ++j) xh[j] = Hd(x[j], i == j ? 1 : 0, v[j], 0);
    hv[i] = f(xh).d;
  }
  return hv;
}

template <class F>
std::vector<double> HdGradient(const F& f, const std::vector<double>& x) {
  std::vector<double> g(x.size());
  std::vector<Hd> xh(x.begin(), x.end());
  for (size_t i = 0; i < x.size(); ++i) {
    xh[i].b = 1;
    g[i] = f(xh).b;
    xh[i].b = 0;
  }
  return g;
}

void ExpectClose(std::span<const float> got, const std::vector<double>& want, double tol,
                 const char* what) {
  double scale = 1e-3;
  for (double w : want) scale = std::max(scale, std::abs(w));
  for (size_t i = 0; i < want.size(); ++i)
    ASSERT_NEAR(got[i], want[i], tol * scale) << what << " entry " << i;
}

struct Tiny {
  MamlPolicyShape shape;
  std::unique_ptr<MamlPolicy> policy;
  std::vector<float> x, v;
  Data data;
  Tiny(int context, nn::Activation act) {
    shape = {.obs_dim = 3, .act_dim = 2, .context_dim = context, .hidden = {4, 3},
             .activation = act};
    policy = std::make_unique<MamlPolicy>(shape);
    Rng rng(7, 3);
    policy->Init(rng, 0.7f);
    x.assign(policy->params().values().begin(), policy->params().values().end());
    const std::vector<float> live = policy->Mask(
        {PolicyPart::kBody, PolicyPart::kHead, PolicyPart::kLogStd, PolicyPart::kContext});
    for (size_t i = 0; i < x.size(); ++i) {
      x[i] += static_cast<float>(0.3 * rng.Normal()) * live[i];  // nonzero biases, log-std, φ
      v.push_back(static_cast<float>(rng.Normal()) * live[i]);
    }
    data = MakeData(6, shape.obs_dim, shape.act_dim, 11);
  }
};

class MamlMath : public ::testing::TestWithParam<std::pair<int, nn::Activation>> {};

TEST_P(MamlMath, GradientAndHessianVectorAreExact) {
  Tiny t(GetParam().first, GetParam().second);
  const Ref<Hd> ref{*t.policy};
  auto loss = [&](const std::vector<Hd>& x) { return ref.PgLoss(x, t.data); };
  MamlPolicyWorkspace ws;
  std::vector<float> grad(t.x.size()), hv(t.x.size());
  const double l = t.policy->PgGradient(t.x, t.data.Batch(), ws, grad);
  EXPECT_NEAR(l, Ref<double>{*t.policy}.PgLoss(ToDouble(t.x), t.data), 1e-5);
  ExpectClose(grad, HdGradient(loss, ToDouble(t.x)), 1e-5, "gradient");
  t.policy->PgHessianVector(t.x, t.data.Batch(), t.v, ws, hv);
  ExpectClose(hv, HdHessianVector(loss, ToDouble(t.x), ToDouble(t.v)), 1e-5, "H v");
}

TEST_P(MamlMath, FisherVectorIsTheKlHessian) {
  Tiny t(GetParam().first, GetParam().second);
  const Ref<Hd> ref{*t.policy};
  const std::vector<double> x0 = ToDouble(t.x);
  auto kl = [&](const std::vector<Hd>& y) { return ref.Kl(x0, y, t.data); };
  MamlPolicyWorkspace ws;
  std::vector<float> fv(t.x.size());
  t.policy->FisherVector(t.x, nn::View(t.data.obs), t.v, ws, fv);
  ExpectClose(fv, HdHessianVector(kl, x0, ToDouble(t.v)), 1e-5, "F v");
}

// The products restricted to a mask's blocks (the inner step's), and along a vector zero off
// them (H (M u)): the wanted entries are the full call's bits, the others 0, and a sparse v
// still gives the exact H v. Masks of MAML, ANIL (head, with and without the log-std) and
// CAVIA (φ).
TEST_P(MamlMath, MaskedProductsAreTheFullOnesOnTheMask) {
  Tiny t(GetParam().first, GetParam().second);
  const Ref<Hd> ref{*t.policy};
  auto loss = [&](const std::vector<Hd>& x) { return ref.PgLoss(x, t.data); };
  using P = PolicyPart;
  std::vector<std::vector<float>> masks = {t.policy->Mask({P::kBody, P::kHead, P::kLogStd}),
                                           t.policy->Mask({P::kHead, P::kLogStd}),
                                           t.policy->Mask({P::kHead})};
  if (t.shape.context_dim > 0) masks.push_back(t.policy->Mask({P::kContext}));
  MamlPolicyWorkspace ws;
  const size_t p = t.x.size();
  std::vector<float> grad(p), hv(p), part(p), mv(p);
  t.policy->PgGradient(t.x, t.data.Batch(), ws, grad);
  t.policy->PgHessianVector(t.x, t.data.Batch(), t.v, ws, hv);
  const std::vector<float> ls = t.policy->Mask({P::kLogStd});
  for (size_t m = 0; m < masks.size(); ++m) {
    const std::vector<float>& mask = masks[m];
    t.policy->PgGradient(t.x, t.data.Batch(), ws, part, mask);
    for (size_t i = 0; i < p; ++i)  // the log-std's entries are always formed
      ASSERT_EQ(part[i], mask[i] != 0 || ls[i] != 0 ? grad[i] : 0.0f) << "mask " << m << " " << i;
    t.policy->PgHessianVector(t.x, t.data.Batch(), t.v, ws, part, mask);
    for (size_t i = 0; i < p; ++i)
      ASSERT_EQ(part[i], mask[i] != 0 || ls[i] != 0 ? hv[i] : 0.0f) << "mask " << m << " " << i;
    for (size_t i = 0; i < p; ++i) mv[i] = mask[i] * t.v[i];
    t.policy->PgHessianVector(t.x, t.data.Batch(), mv, ws, part);
    ExpectClose(part, HdHessianVector(loss, ToDouble(t.x), ToDouble(mv)), 1e-5, "H (M v)");
  }
}

// A prepared point (what TRPO's CG iterations share per task) gives the bits of the products
// that prepare their own, and a point is refused for products it was not prepared for.
TEST_P(MamlMath, PreparedPointsGiveTheSameBits) {
  Tiny t(GetParam().first, GetParam().second);
  using P = PolicyPart;
  const size_t p = t.x.size();
  MamlPolicyWorkspace ws, other;
  MamlPolicyPoint pg, fisher;
  t.policy->PreparePgPoint(t.x, t.data.Batch(), other, pg);
  t.policy->PrepareFisherPoint(t.x, nn::View(t.data.obs), fisher);
  std::vector<float> want(p), got(p), mv(p);
  for (const std::vector<float>& mask :
       {t.policy->Mask({P::kBody, P::kHead, P::kLogStd}), t.policy->Mask({P::kHead, P::kLogStd}),
        t.policy->Mask({P::kContext})}) {
    for (size_t i = 0; i < p; ++i) mv[i] = mask[i] * t.v[i];
    t.policy->PgHessianVector(t.x, t.data.Batch(), t.v, ws, want, mask);
    t.policy->PgHessianVector(pg, t.x, t.data.Batch(), t.v, other, got, mask);
    EXPECT_EQ(got, want);
    t.policy->PgHessianVector(t.x, t.data.Batch(), mv, ws, want);
    t.policy->PgHessianVector(pg, t.x, t.data.Batch(), mv, other, got);
    EXPECT_EQ(got, want);
  }
  t.policy->FisherVector(t.x, nn::View(t.data.obs), t.v, ws, want);
  t.policy->FisherVector(fisher, t.x, t.v, other, got);
  EXPECT_EQ(got, want);
  EXPECT_THROW(t.policy->PgHessianVector(fisher, t.x, t.data.Batch(), t.v, ws, got), Error);
  const Data fewer = MakeData(4, t.shape.obs_dim, t.shape.act_dim, 12);
  EXPECT_THROW(t.policy->PgHessianVector(pg, t.x, fewer.Batch(), t.v, ws, got), Error);
}

INSTANTIATE_TEST_SUITE_P(Shapes, MamlMath,
                         ::testing::Values(std::pair{0, nn::Activation::kTanh},
                                           std::pair{2, nn::Activation::kTanh},
                                           std::pair{2, nn::Activation::kRelu}));

// F(θ) = L_out(x'(θ)), x'(θ) = θ - α M ∇L_in(θ), by central differences in double, against
// Jᵀ ∇L_out(x') from the float code, for MAML, ANIL (head + log-std) and CAVIA (φ).
void CheckMetaGradient(std::initializer_list<PolicyPart> adapted, bool context) {
  Tiny t(context ? 2 : 0, nn::Activation::kTanh);
  const std::vector<float> mask = t.policy->Mask(adapted);
  const std::vector<float> outer =
      t.policy->Mask({PolicyPart::kBody, PolicyPart::kHead, PolicyPart::kLogStd});
  if (context)  // CAVIA: φ starts at 0 for every task
    for (size_t i = 0; i < t.x.size(); ++i) t.x[i] *= outer[i];
  const Data val = MakeData(5, t.shape.obs_dim, t.shape.act_dim, 23);
  const float lr = 0.5f;
  const InnerStep step{t.policy.get(), mask, lr, false};
  InnerScratch scratch;
  std::vector<float> xp(t.x.size()), u(t.x.size()), meta(t.x.size());
  Adapt(step, t.x, t.data.Batch(), scratch, xp);
  MamlPolicyWorkspace ws;
  t.policy->PgGradient(xp, val.Batch(), ws, u);
  MamlPolicyPoint at;
  t.policy->PreparePgPoint(t.x, t.data.Batch(), ws, at);
  BackThroughInner(step, at, t.x, t.data.Batch(), u, scratch, meta);

  const Ref<Hd> ref{*t.policy};
  const Ref<double> ref_d{*t.policy};
  auto objective = [&](std::vector<double> x) {
    const std::vector<double> g =
        HdGradient([&](const std::vector<Hd>& y) { return ref.PgLoss(y, t.data); }, x);
    for (size_t i = 0; i < x.size(); ++i) x[i] -= lr * mask[i] * g[i];
    return ref_d.PgLoss(x, val);
  };
  const std::vector<double> x0 = ToDouble(t.x);
  double max_err = 0, max_first_order_err = 0, scale = 1e-3;
  for (size_t i = 0; i < x0.size(); ++i) {
    if (outer[i] == 0) continue;
    std::vector<double> up = x0, dn = x0;
    up[i] += 1e-5;
    dn[i] -= 1e-5;
    const double fd = (objective(up) - objective(dn)) / 2e-5;
    scale = std::max(scale, std::abs(fd));
    max_err = std::max(max_err, std::abs(meta[i] - fd));
    max_first_order_err = std::max(max_first_order_err, std::abs(u[i] - fd));
  }
  EXPECT_LT(max_err, 2e-5 * scale);
  // the second-order term matters here, so a first-order gradient would fail the check above
  EXPECT_GT(max_first_order_err, 100 * max_err);
}

TEST(MamlMetaGradient, MamlMatchesFiniteDifferences) {
  CheckMetaGradient({PolicyPart::kBody, PolicyPart::kHead, PolicyPart::kLogStd}, false);
}
TEST(MamlMetaGradient, AnilMatchesFiniteDifferences) {
  CheckMetaGradient({PolicyPart::kHead, PolicyPart::kLogStd}, false);
}
TEST(MamlMetaGradient, CaviaMatchesFiniteDifferences) {
  CheckMetaGradient({PolicyPart::kContext}, true);
}

TEST(MamlMask, PartsCoverTheSlabOnce) {
  Tiny t(2, nn::Activation::kTanh);
  const auto body = t.policy->Mask({PolicyPart::kBody}), head = t.policy->Mask({PolicyPart::kHead}),
             ls = t.policy->Mask({PolicyPart::kLogStd}),
             ctx = t.policy->Mask({PolicyPart::kContext});
  int64_t live = 0;
  for (size_t i = 0; i < body.size(); ++i) {
    EXPECT_LE(body[i] + head[i] + ls[i] + ctx[i], 1.0f);
    live += body[i] + head[i] + ls[i] + ctx[i];
  }
  // (3+2)x4+4 + 4x3+3 | 3x2+2 | 2 | 2
  EXPECT_EQ(live, 24 + 15 + 8 + 2 + 2);
  EXPECT_EQ(std::count(head.begin(), head.end(), 1.0f), 8);
  EXPECT_EQ(std::count(ctx.begin(), ctx.end(), 1.0f), 2);
}

TEST(LinearBaseline, MatchesADirectLeastSquaresSolve) {
  const int ds = 3, n = 50;
  Rng rng(5, 9);
  nn::RowMatrix obs(n, ds);
  std::vector<int64_t> t(n);
  std::vector<float> y(n);
  for (int r = 0; r < n; ++r) {
    for (int j = 0; j < ds; ++j) obs(r, j) = static_cast<float>(rng.Normal());
    t[r] = r % 25;
    y[r] = static_cast<float>(rng.Normal() * 3 + obs(r, 0));
  }
  LinearBaseline b(ds, 1e-5);
  b.Fit(nn::View(obs), t, y);
  // argmin |X w - y|² + c |w|², as least squares on [X; √c I] by QR
  const int f = 2 * ds + 4;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n + f, f);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n + f);
  for (int r = 0; r < n; ++r) {
    for (int j = 0; j < ds; ++j) {
      a(r, j) = obs(r, j);
      a(r, ds + j) = double(obs(r, j)) * obs(r, j);
    }
    const double u = t[r] / 100.0;
    a(r, 2 * ds) = u;
    a(r, 2 * ds + 1) = u * u;
    a(r, 2 * ds + 2) = u * u * u;
    a(r, 2 * ds + 3) = 1;
    rhs(r) = y[r];
  }
  a.bottomRows(f) = std::sqrt(1e-5) * Eigen::MatrixXd::Identity(f, f);
  const Eigen::VectorXd w = a.colPivHouseholderQr().solve(rhs);
  for (int j = 0; j < f; ++j) EXPECT_NEAR(b.coeffs()[j], w(j), 1e-6 * (1 + std::abs(w(j))));
  EXPECT_EQ(b.reg_used(), 1e-5);
  std::vector<float> pred(n);
  b.Predict(nn::View(obs), t, pred);
  const Eigen::VectorXd want = a.topRows(n) * w;
  for (int r = 0; r < n; ++r) EXPECT_NEAR(pred[r], want(r), 1e-4);
}

TEST(LinearBaseline, NonFiniteReturnsFailAfterTheRetries) {
  nn::RowMatrix obs = nn::RowMatrix::Ones(4, 2);
  std::vector<int64_t> t = {0, 1, 2, 3};
  std::vector<float> y = {1, NAN, 2, 3};
  LinearBaseline b(2);
  try {
    b.Fit(nn::View(obs), t, y);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("linear baseline"), std::string::npos) << e.what();
  }
}

TEST(Trpo, ConjugateGradientSolvesASpdSystem) {
  const int n = 6;
  Eigen::MatrixXf m = Eigen::MatrixXf::Random(n, n);
  const Eigen::MatrixXf a = m * m.transpose() + Eigen::MatrixXf::Identity(n, n);
  std::vector<float> b(n), x(n);
  for (int i = 0; i < n; ++i) b[i] = static_cast<float>(i) - 2.5f;
  const LinearOperator op = [&](std::span<const float> v, std::span<float> out) {
    Eigen::Map<Eigen::VectorXf>(out.data(), n) =
        a * Eigen::Map<const Eigen::VectorXf>(v.data(), n);
  };
  ConjugateGradient(op, b, 50, 1e-12, x);
  const Eigen::VectorXf want = a.ldlt().solve(Eigen::Map<const Eigen::VectorXf>(b.data(), n));
  for (int i = 0; i < n; ++i) EXPECT_NEAR(x[i], want(i), 1e-3 * (1 + std::abs(want(i))));
}

// The policy-gradient surrogate of a tiny policy: the accepted step keeps the KL (recomputed
// independently in double) under max_kl and lowers the loss.
TEST(Trpo, AcceptedStepSatisfiesTheKlBound) {
  Tiny t(0, nn::Activation::kTanh);
  std::vector<float> log_old(t.data.obs.rows());
  MamlPolicyWorkspace ws;
  t.policy->LogProb(t.x, nn::View(t.data.obs), nn::View(t.data.act), ws, log_old);
  const std::vector<double> x0 = ToDouble(t.x);
  const Ref<double> ref{*t.policy};
  auto evaluate = [&](std::span<const float> y) {
    std::vector<float> lp(log_old.size());
    t.policy->LogProb(y, nn::View(t.data.obs), nn::View(t.data.act), ws, lp);
    LossAndKl e;
    for (size_t r = 0; r < lp.size(); ++r) e.loss -= std::exp(lp[r] - log_old[r]) * t.data.w[r];
    e.kl = ref.Kl(x0, ToDouble(y), t.data);
    return e;
  };
  std::vector<float> grad(t.x.size());
  t.policy->PgGradient(t.x, t.data.Batch(), ws, grad);
  const LinearOperator fisher = [&](std::span<const float> v, std::span<float> out) {
    t.policy->FisherVector(t.x, nn::View(t.data.obs), v, ws, out);
  };
  const TrpoConfig config{.max_kl = 0.01};
  std::vector<float> theta = t.x;
  const TrpoResult r = TrpoStep(config, theta, grad, evaluate(t.x).loss, fisher, evaluate);
  ASSERT_TRUE(r.accepted);
  EXPECT_LT(ref.Kl(x0, ToDouble(theta), t.data), config.max_kl);
  EXPECT_LT(evaluate(theta).loss, r.loss_before);
  // the quadratic model puts the first try at KL ≈ max_kl: it is not a vanishing step
  EXPECT_GT(ref.Kl(x0, ToDouble(theta), t.data), 0.01 * config.max_kl);
  EXPECT_NE(theta, t.x);
}

}  // namespace
}  // namespace apb::rl
