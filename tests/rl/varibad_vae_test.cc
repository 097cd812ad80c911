// VariBAD's VAE pieces: the encoder's acting steps against its sequence forward, the ELBO's KL
// and reconstruction terms against a hand computation from the beliefs, every parameter's
// gradient against finite differences, and the trajectory buffer.
#include "rl/algos/varibad_vae.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "common/expect_error.h"
#include "../nn/test_util.h"

namespace apb::rl {
namespace {

constexpr int kObs = 3, kAct = 2;
constexpr int64_t kT = 4, kB = 2;

VaribadVaeConfig Small() {
  VaribadVaeConfig c;
  c.encoder = {.action_embed = 3, .state_embed = 4, .reward_embed = 2, .hidden = 5, .latent = 2};
  c.decoder_hidden = {6};
  c.kl_weight = 0.3;
  c.tbptt = 0;
  c.elbo_samples = 3;
  c.decode_samples = 4;
  return c;
}

TrajectoryBatch RandomBatch(Rng& rng) {
  TrajectoryBatch b;
  b.steps = kT;
  b.batch = kB;
  auto fill = [&](std::vector<float>& v, int64_t n) {
    v.resize(n);
    for (float& x : v) x = static_cast<float>(rng.Normal());
  };
  fill(b.obs, kT * kB * kObs);
  fill(b.next_obs, kT * kB * kObs);
  fill(b.action, kT * kB * kAct);
  fill(b.reward, kT * kB);
  return b;
}

nn::ConstMatrixView View(const std::vector<float>& v, int64_t cols) {
  return {v.data(), static_cast<int64_t>(v.size()) / cols, cols};
}

TEST(VaribadEncoder, StepsGiveTheSequenceBeliefBitsAndThePriorFirst) {
  VaribadVae vae(Small(), kObs, kAct, 3);
  Rng rng(1);
  const TrajectoryBatch b = RandomBatch(rng);
  const VaribadEncoder& enc = vae.encoder();
  VaribadEncoderCache seq = enc.MakeCache(kT, kB), step = enc.MakeCache(1, kB);
  enc.Forward(View(b.action, kAct), View(b.reward, 1), View(b.next_obs, kObs), kT, seq);
  const nn::ConstMatrixView beliefs = enc.Beliefs(seq, kT, kB);
  nn::RowMatrix hidden = nn::RowMatrix::Zero(kB, enc.hidden()), belief(kB, 2 * enc.latent());
  enc.Prior(nn::View(belief));
  const size_t width = kB * 2 * enc.latent();
  EXPECT_EQ(std::memcmp(belief.data(), beliefs.data, width * sizeof(float)), 0);
  for (int64_t t = 0; t < kT; ++t) {
    enc.Step({b.action.data() + t * kB * kAct, kB, kAct}, {b.reward.data() + t * kB, kB, 1},
             {b.next_obs.data() + t * kB * kObs, kB, kObs}, nn::View(hidden), nn::View(belief),
             step);
    EXPECT_EQ(std::memcmp(belief.data(), beliefs.data + (t + 1) * width, width * sizeof(float)), 0)
        << "step " << t;
  }
}

// The loss from the beliefs by the closed forms, in double, one decode at a time.
TEST(VaribadVae, LossEqualsAHandComputationFromTheBeliefs) {
  VaribadVae vae(Small(), kObs, kAct, 5);
  Rng rng(2);
  const TrajectoryBatch b = RandomBatch(rng);
  const VaeSample s = vae.DrawSample(kT, kB, rng);
  const VaeLoss loss = vae.LossAndGradients(b, s);

  const VaribadEncoder& enc = vae.encoder();
  const int64_t l = enc.latent();
  VaribadEncoderCache cache = enc.MakeCache(kT, kB);
  enc.Forward(View(b.action, kAct), View(b.reward, 1), View(b.next_obs, kObs), kT, cache);
  const nn::ConstMatrixView q = enc.Beliefs(cache, kT, kB);
  auto mu = [&](int64_t t, int64_t bb, int64_t k) { return double(q.Row(t * kB + bb)[k]); };
  auto lv = [&](int64_t t, int64_t bb, int64_t k) { return double(q.Row(t * kB + bb)[l + k]); };
  nn::MlpCache dec_cache = vae.decoder().MakeCache(1);
  double kl = 0.0, rec = 0.0;
  for (int64_t bb = 0; bb < kB; ++bb)
    for (int64_t e = 0; e < s.elbos; ++e) {
      const int64_t t = s.elbo_t[bb * s.elbos + e];
      for (int64_t k = 0; k < l; ++k) {  // KL(N(m1, v1) ‖ N(m0, v0)), N(0, 1) before the prior
        const double m1 = mu(t, bb, k), v1 = std::exp(lv(t, bb, k));
        const double m0 = t == 0 ? 0.0 : mu(t - 1, bb, k), v0 = t == 0 ? 1.0 : std::exp(lv(t - 1, bb, k));
        kl += 0.5 * (std::log(v0 / v1) + (v1 + (m1 - m0) * (m1 - m0)) / v0 - 1.0) / kB;
      }
      std::vector<float> z(l);
      for (int64_t k = 0; k < l; ++k)
        z[k] = static_cast<float>(mu(t, bb, k) + std::exp(0.5 * lv(t, bb, k)) * s.eps(bb * s.elbos + e, k));
      for (int64_t d = 0; d < s.decodes; ++d) {
        const int64_t row = s.decode_j[(bb * s.elbos + e) * s.decodes + d] * kB + bb;
        std::vector<float> in(z);
        in.insert(in.end(), b.next_obs.begin() + row * kObs, b.next_obs.begin() + (row + 1) * kObs);
        in.insert(in.end(), b.obs.begin() + row * kObs, b.obs.begin() + (row + 1) * kObs);
        in.insert(in.end(), b.action.begin() + row * kAct, b.action.begin() + (row + 1) * kAct);
        vae.decoder().Forward({in.data(), 1, static_cast<int64_t>(in.size())}, 1, dec_cache);
        const double err = vae.decoder().Output(dec_cache, 1).data[0] - double(b.reward[row]);
        rec += err * err / kB;
      }
    }
  EXPECT_NEAR(loss.kl, kl, 1e-5 * (1 + kl));
  EXPECT_NEAR(loss.reconstruction, rec, 1e-5 * (1 + rec));
  EXPECT_NEAR(loss.total, rec + 0.3 * kl, 1e-5 * (1 + rec + kl));
  EXPECT_GT(kl, 0.0);
}

void CheckGradients(VaribadVaeConfig config) {
  VaribadVae vae(config, kObs, kAct, 7);
  Rng rng(3);
  const TrajectoryBatch b = RandomBatch(rng);
  const VaeSample s = vae.DrawSample(kT, kB, rng);
  vae.LossAndGradients(b, s);
  nn::ParamSet& p = vae.params();
  const std::vector<float> grads(p.grads().begin(), p.grads().end());
  auto loss = [&] { return vae.LossAndGradients(b, s).total; };
  nn::testing::GradCheck opt;
  opt.eps = 5e-4;  // ReLU kinks among hundreds of decoder rows
  for (const nn::TensorInfo& t : p.tensors()) {
    nn::testing::ExpectGradient(p.values().subspan(t.offset, t.size),
                                std::span<const float>(grads).subspan(t.offset, t.size), loss, opt,
                                t.name.c_str());
  }
}

TEST(VaribadVae, RewardElboGradientsMatchFiniteDifferences) { CheckGradients(Small()); }

TEST(VaribadVae, StateDecoderWithEveryElboAndDecodeMatchesFiniteDifferences) {
  VaribadVaeConfig c = Small();
  c.decode_state = true;
  c.elbo_samples = 0;
  c.decode_samples = 0;
  CheckGradients(c);
}

TEST(VaribadBuffer, KeepsWholeRolloutColumnsAndGathersThemTimeMajor) {
  RolloutStore rollout(2, 3, 1, 1);
  for (int t = 0; t < 3; ++t) {
    const std::vector<float> obs = {float(t), float(10 + t)}, act = {0.5f * t, -0.5f * t};
    const std::vector<float> rew = {float(100 + t), float(200 + t)};
    const std::vector<float> next = {float(t + 1), float(11 + t)}, lp = {0, 0};
    const std::vector<uint8_t> term = {0, 0}, trunc = {0, uint8_t(t == 1)};
    rollout.Add({2, 1, 1, obs, act, rew, next, term, trunc}, lp);
  }
  VaribadBuffer buffer(3, 3, 1, 1);
  buffer.Add(rollout);
  buffer.Add(rollout);  // 4 trajectories into a ring of 3: slot 0 is env 1 of the second add
  EXPECT_EQ(buffer.size(), 3);
  TrajectoryBatch out;
  const std::vector<int64_t> slots = {0, 2};  // env 1 and env 0 of the second add
  buffer.Gather(slots, out);
  EXPECT_EQ(out.reward, (std::vector<float>{200, 100, 201, 101, 202, 102}));
  EXPECT_EQ(out.obs, (std::vector<float>{10, 0, 11, 1, 12, 2}));
  EXPECT_EQ(out.action, (std::vector<float>{-0.0f, 0, -0.5f, 0.5f, -1, 1}));
  RolloutStore short_rollout(2, 2, 1, 1);
  apb::testing::ExpectErrorMentions([&] { buffer.Add(short_rollout); }, "3-step trajectories");
}

}  // namespace
}  // namespace apb::rl
