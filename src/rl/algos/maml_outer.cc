// MamlLearner's outer step (rl/algos/maml.h): TRPO on θ for the post-adaptation surrogate,
// with the gradient and the Fisher product taken through each task's inner step.
#include <tbb/parallel_for.h>

#include <cmath>
#include <vector>

#include "rl/algos/maml.h"
#include "rl/algos/maml_rows.h"

namespace apb::rl {

// out = O ⊙ mean_k task_out_k, summed in task order.
void MamlLearner::ReduceTasks(std::span<float> out) {
  const size_t p = policy_->size();
  const int k = dims_.num_learners;
  for (size_t i = 0; i < p; ++i) {
    double s = 0.0;
    for (int t = 0; t < k; ++t) s += task_out_[t * p + i];
    out[i] = static_cast<float>(outer_mask_[i] * s / k);
  }
}

void MamlLearner::PreparePoints() {
  const int k = dims_.num_learners;
  train_points_.resize(k);  // left unprepared in first order, where nothing reads them
  valid_points_.resize(k);
  tbb::parallel_for(0, k, [&](int t) {
    if (!config_.first_order)
      policy_->PreparePgPoint(theta(), Batch(*train_, t), scratch_->local().inner.ws,
                              train_points_[t]);
    policy_->PrepareFisherPoint(adapted(t), Batch(*valid_, t).obs, valid_points_[t]);
  });
}

void MamlLearner::MetaGradient(std::span<float> g) {
  const size_t p = policy_->size();
  tbb::parallel_for(0, dims_.num_learners, [&](int k) {
    Scratch& s = scratch_->local();
    s.p.resize(p);
    policy_->PgGradient(adapted(k), Batch(*valid_, k), s.inner.ws, s.p);
    BackThroughInner(step_, train_points_[k], theta(), Batch(*train_, k), s.p, s.inner,
                     {task_out_.data() + k * p, p});
  });
  ReduceTasks(g);
}

void MamlLearner::FisherProduct(std::span<const float> v, std::span<float> out) {
  const size_t p = policy_->size();
  tbb::parallel_for(0, dims_.num_learners, [&](int k) {
    Scratch& s = scratch_->local();
    s.p.resize(p);
    s.q.resize(p);
    const PgBatch train = Batch(*train_, k);
    ForwardThroughInner(step_, train_points_[k], theta(), train, v, s.inner, s.p);
    policy_->FisherVector(valid_points_[k], adapted(k), s.p, s.inner.ws, s.q);
    BackThroughInner(step_, train_points_[k], theta(), train, s.q, s.inner,
                     {task_out_.data() + k * p, p});
  });
  ReduceTasks(out);
}

// The post-adaptation surrogate -mean ratio·A and mean KL(π_old ‖ π_new), θ'_k re-adapted
// from `theta`.
LossAndKl MamlLearner::Evaluate(std::span<const float> theta) {
  const size_t p = policy_->size();
  const int k = dims_.num_learners, da = dims_.act_dim;
  const int64_t per = valid_->per;
  std::vector<double> loss(k), kl(k);
  tbb::parallel_for(0, k, [&](int task) {
    Scratch& s = scratch_->local();
    s.p.resize(p);
    s.lp.resize(per);
    Adapt(step_, theta, Batch(*train_, task), s.inner, s.p);
    const PgBatch b = Batch(*valid_, task);
    policy_->LogProb(s.p, b.obs, b.action, s.inner.ws, s.lp);
    const float* mean = policy_->Mean(s.inner.ws).data;
    const float* ls = policy_->LogStd(s.p).data;
    const float* ls_old = old_log_std_.data() + task * da;
    double l = 0.0, d = 0.0;
    for (int64_t r = 0; r < per; ++r) {
      const int64_t i = task * per + r;
      l -= std::exp(double(s.lp[r]) - old_log_prob_[i]) * valid_->adv[i];
      for (int j = 0; j < da; ++j) {
        const double diff = double(old_mean_(i, j)) - mean[r * da + j];
        d += ls[j] - ls_old[j] +
             (std::exp(2.0 * ls_old[j]) + diff * diff) / (2.0 * std::exp(2.0 * ls[j])) - 0.5;
      }
    }
    loss[task] = l / per;
    kl[task] = d / per;
  });
  LossAndKl e;
  for (int t = 0; t < k; ++t) {
    e.loss += loss[t] / k;
    e.kl += kl[t] / k;
  }
  return e;
}

TrpoResult MamlLearner::OuterStep() {
  const size_t p = policy_->size();
  std::vector<float> g(p);
  PreparePoints();
  MetaGradient(g);
  double loss_before = 0.0;  // the surrogate at θ: ratio 1
  for (int t = 0; t < dims_.num_learners; ++t) {
    double l = 0.0;
    for (int64_t r = 0; r < valid_->per; ++r) l -= valid_->adv[t * valid_->per + r];
    loss_before += l / valid_->per / dims_.num_learners;
  }
  return TrpoStep(
      config_.trpo, policy_->params().values(), g, loss_before,
      [&](std::span<const float> v, std::span<float> out) { FisherProduct(v, out); },
      [&](std::span<const float> th) { return Evaluate(th); });
}

}  // namespace apb::rl
