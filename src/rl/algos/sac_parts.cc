// SAC's update split into parts (rl/algos/sac.h, "the update split into parts"): the same
// losses as UpdateFromBatch, each weight gradient a sum of per-part gradients, every part its
// own GEMMs over its own rows, so that where the parts are computed does not change the bits.
#include <algorithm>

#include <oneapi/tbb/parallel_for.h>

#include "common/error.h"
#include "common/lap_timer.h"
#include "rl/algos/sac.h"

namespace apb::rl {
namespace {

void CopyInto(std::span<const float> from, std::span<float> to) {
  std::copy_n(from.begin(), to.size(), to.begin());
}

}  // namespace

void SacLearner::CheckParts(int64_t rows, int64_t part_rows) const {
  APB_CHECK(dims_.num_learners == 1 && nets_->value != nullptr);
  APB_CHECK(part_rows >= 1 && rows >= 0 && rows % part_rows == 0 && rows <= config_.batch_size);
}

int64_t SacLearner::CriticPartSize() const { return nets_->critic.params().size(); }

int64_t SacLearner::ActorPartSize() const {
  return nets_->actor_params.size() + nets_->value_params.size() + 1;
}

void SacLearner::CriticPartGrads(const StackedBatch& batch, int64_t rows, int64_t part_rows,
                                 float* parts, int64_t stride, nn::MatrixView d_obs) {
  CheckParts(rows, part_rows);
  if (rows == 0) return;
  LapTimer timer;
  SacNetworks& n = *nets_;
  CriticErrors(batch, rows, rows);
  const int64_t size = n.critic.params().size();
  const nn::ConstMatrixView sa = nn::TopRows(critic_cache_.obs_act, rows);
  const nn::ConstMatrixView d_q[2] = {nn::TopRows(d_q1_, rows), nn::TopRows(d_q2_, rows)};
  const std::span<const float> values = n.critic.params().values();
  tbb::parallel_for(int64_t{0}, rows / part_rows, [&](int64_t p) {
    const std::span<float> grads(parts + p * stride, size);
    std::fill(grads.begin(), grads.end(), 0.0f);
    for (int head = 0; head < 2; ++head) {
      nn::MatrixView d_sa = nn::TopRows(critic_cache_.d_obs_act[head], rows);
      n.critic.q(head).BackwardRows(values, grads, 0, sa, d_q[head], p * part_rows, part_rows,
                                    critic_cache_.q[head], 1.0f, true, &d_sa, nn::Exec::kSerial);
    }
  });
  nn::CheckShape("SacLearner d_obs", d_obs, rows, dims_.obs_dim);
  for (int64_t r = 0; r < rows; ++r)
    for (int64_t c = 0; c < dims_.obs_dim; ++c)
      d_obs.Row(r)[c] = critic_cache_.d_obs_act[0](r, c) + critic_cache_.d_obs_act[1](r, c);
  timer.Lap(&timing_.critic);
}

double SacLearner::SquaredErrors(int64_t r0, int64_t n) const {
  double sum = 0.0;
  for (int64_t r = r0; r < r0 + n; ++r) sum += sq_error_[r];
  return sum;
}

void SacLearner::ApplyCriticParts(std::span<const float> summed) {
  APB_CHECK(static_cast<int64_t>(summed.size()) == CriticPartSize());
  LapTimer timer;
  SacNetworks& n = *nets_;
  ++num_updates_;
  CopyInto(summed, n.critic.params().grads());
  n.critic_adam->Step(n.critic.params());
  timer.Lap(&timing_.critic);
}

void SacLearner::ActorPartGrads(const StackedBatch& batch, int64_t rows, int64_t part_rows,
                                std::span<Rng> streams, float* parts, int64_t stride) {
  CheckParts(rows, part_rows);
  if (rows == 0) return;
  APB_CHECK(static_cast<int64_t>(streams.size()) == rows / part_rows);
  LapTimer timer;
  SacNetworks& n = *nets_;
  ActorAndValueErrors(batch, rows, rows, streams);
  const int64_t actor_size = n.actor_params.size(), value_size = n.value_params.size();
  const nn::ConstMatrixView obs{batch.obs.data(), rows, dims_.obs_dim};
  const double target = config_.target_entropy_per_dim * dims_.act_dim;
  const float* log_pi = head_.LogProb(head_cache_, rows).data;
  tbb::parallel_for(int64_t{0}, rows / part_rows, [&](int64_t p) {
    const int64_t r0 = p * part_rows;
    const std::span<float> actor(parts + p * stride, actor_size);
    const std::span<float> value(parts + p * stride + actor_size, value_size);
    std::fill(actor.begin(), actor.end(), 0.0f);
    std::fill(value.begin(), value.end(), 0.0f);
    n.actor.BackwardRows(n.actor_params.values(), actor, 0, obs, nn::TopRows(d_out_, rows), r0,
                         part_rows, actor_cache_, 1.0f, true, nullptr, nn::Exec::kSerial);
    n.value->BackwardRows(n.value_params.values(), value, 0, obs, nn::TopRows(d_v_, rows), r0,
                          part_rows, value_cache_, 1.0f, true, nullptr, nn::Exec::kSerial);
    double alpha_term = 0.0;
    for (int64_t r = r0; r < r0 + part_rows; ++r) alpha_term += log_pi[r] + target;
    parts[p * stride + actor_size + value_size] = static_cast<float>(alpha_term);
  });
  timer.Lap(&timing_.actor);
}

void SacLearner::ApplyActorParts(std::span<const float> summed) {
  APB_CHECK(static_cast<int64_t>(summed.size()) == ActorPartSize());
  LapTimer timer;
  SacNetworks& n = *nets_;
  const int64_t actor_size = n.actor_params.size(), value_size = n.value_params.size();
  CopyInto(summed, n.actor_params.grads());
  n.actor_adam->Step(n.actor_params);
  CopyInto(summed.subspan(actor_size), n.value_params.grads());
  n.value_adam->Step(n.value_params);
  timer.Lap(&timing_.actor);
  if (config_.learn_alpha) {
    // α's loss -mean log α (log π + target): d/d log α = -mean(log π + target)
    n.alpha_params.Grad(n.log_alpha)[0] = -summed[actor_size + value_size] / config_.batch_size;
    n.alpha_adam->Step(n.alpha_params);
  }
  timer.Lap(&timing_.alpha);
  PolyakStep();
  timer.Lap(&timing_.polyak);
}

}  // namespace apb::rl
