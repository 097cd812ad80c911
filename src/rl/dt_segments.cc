#include "rl/dt_segments.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "common/error.h"

namespace apb::rl {

void DtBatch::Resize(int64_t b, int64_t s, int64_t state_dim, int64_t context_dim,
                     int64_t act_dim) {
  batch = b;
  steps = s;
  const int64_t n = b * s;
  returns_to_go.setZero(n, 1);
  states.setZero(n, state_dim);
  contexts.setZero(n, context_dim);
  actions.setZero(n, act_dim);
  timesteps.assign(n, 0);
  mask.assign(n, 0);
  task.assign(b, 0);
}

nn::DtSegment DtBatch::View() const {
  return {batch, steps, nn::View(returns_to_go), nn::View(states), nn::View(contexts),
          nn::View(actions), timesteps, mask};
}

DtSegmentSampler::DtSegmentSampler(std::vector<const storage::Dataset*> tasks,
                                   const DtSegmentConfig& config)
    : config_(config) {
  if (tasks.empty()) throw Error("meta-dt: no task datasets");
  if (config.horizon < 1 || config.prompt_length < 0 || config.context_horizon < 1 ||
      config.max_timestep < 1 || !(config.return_scale > 0) || config.context_dim < 1)
    throw Error("meta-dt: bad segment settings (horizon, prompt_length, context_horizon, "
                "max_timestep, return_scale, context_dim must be positive)");
  state_dim_ = tasks[0]->info.obs_dim;
  act_dim_ = tasks[0]->info.act_dim;
  segment_offsets_.push_back(0);
  std::vector<double> sum(state_dim_, 0.0), sum_sq(state_dim_, 0.0);
  int64_t total = 0;
  for (size_t k = 0; k < tasks.size(); ++k) {
    const storage::Dataset& d = *tasks[k];
    const std::string what = "meta-dt: task " + std::to_string(k) + " (" +
                             d.info.task_family + " " + std::to_string(d.info.task_param) + ")";
    if (d.info.obs_dim != state_dim_ || d.info.act_dim != act_dim_)
      throw Error(what + ": obs/act width differs from task 0's");
    if (d.size() == 0 || d.episode_starts.empty()) throw Error(what + ": no transitions");
    Task t;
    t.data = &d;
    t.bounds = d.episode_starts;
    t.bounds.push_back(d.size());
    t.rtg.assign(d.size(), 0.0);
    std::vector<double> returns;
    for (size_t e = 0; e + 1 < t.bounds.size(); ++e) {
      double acc = 0;
      for (int64_t r = t.bounds[e + 1] - 1; r >= t.bounds[e]; --r) t.rtg[r] = acc += d.rewards[r];
      returns.push_back(acc);
    }
    t.return_min = *std::min_element(returns.begin(), returns.end());
    t.return_max = *std::max_element(returns.begin(), returns.end());
    std::vector<int64_t> order(returns.size());
    std::iota(order.begin(), order.end(), 0);
    // highest return first; ties to the earlier episode, so the choice is deterministic
    std::stable_sort(order.begin(), order.end(),
                     [&](int64_t a, int64_t b) { return returns[a] > returns[b]; });
    t.top.assign(order.begin(), order.begin() + std::min<size_t>(3, order.size()));
    for (int64_t r = 0; r < d.size(); ++r)
      for (int64_t j = 0; j < state_dim_; ++j) {
        const double x = d.observations[r * state_dim_ + j];
        sum[j] += x;
        sum_sq[j] += x * x;
      }
    total += d.size();
    segment_offsets_.push_back(total);
    tasks_.push_back(std::move(t));
  }
  mean_.resize(state_dim_);
  std_.resize(state_dim_);
  for (int64_t j = 0; j < state_dim_; ++j) {
    const double m = sum[j] / total;
    mean_[j] = static_cast<float>(m);
    std_[j] = static_cast<float>(std::sqrt(std::max(0.0, sum_sq[j] / total - m * m)) + 1e-6);
  }
}

void DtSegmentSampler::SetStateNormalization(std::span<const float> mean,
                                             std::span<const float> std) {
  if (static_cast<int64_t>(mean.size()) != state_dim_ ||
      static_cast<int64_t>(std.size()) != state_dim_)
    throw Error("meta-dt: state mean/std of " + std::to_string(mean.size()) + "/" +
                std::to_string(std.size()) + " values for states of " +
                std::to_string(state_dim_));
  mean_.assign(mean.begin(), mean.end());
  std_.assign(std.begin(), std.end());
}

int64_t DtSegmentSampler::num_episodes(int task) const {
  return static_cast<int64_t>(tasks_.at(task).bounds.size()) - 1;
}

int64_t DtSegmentSampler::EpisodeOf(int task, int64_t row) const {
  const std::vector<int64_t>& b = tasks_.at(task).bounds;
  APB_CHECK(row >= 0 && row < b.back());
  return std::upper_bound(b.begin(), b.end(), row) - b.begin() - 1;
}

void DtSegmentSampler::Windows(int task, std::span<const int64_t> rows,
                               ContextWindows* out) const {
  const int64_t h = config_.context_horizon, n = static_cast<int64_t>(rows.size());
  out->states.setZero(h * n, state_dim_);
  out->actions.setZero(h * n, act_dim_);
  out->rewards.setZero(h * n, 1);
  for (int64_t i = 0; i < n; ++i) FillWindow(task, rows[i], i, n, out);
}

void DtSegmentSampler::FillWindow(int task, int64_t row, int64_t i, int64_t n,
                                  ContextWindows* out) const {
  const storage::Dataset& d = *tasks_.at(task).data;
  const int64_t h = config_.context_horizon;
  APB_CHECK(i < n && out->states.rows() == h * n && out->actions.rows() == h * n &&
            out->rewards.rows() == h * n);
  const int64_t first = std::max(row - h, EpisodeBegin(task, EpisodeOf(task, row)));
  // transition row - h + j at window step j; the steps before the episode are zero
  for (int64_t j = 0; j < h - (row - first); ++j) {
    out->states.row(j * n + i).setZero();
    out->actions.row(j * n + i).setZero();
    out->rewards(j * n + i, 0) = 0;
  }
  for (int64_t src = first; src < row; ++src) {
    const int64_t dst = (h - (row - src)) * n + i;
    std::copy_n(&d.observations[src * state_dim_], state_dim_, out->states.row(dst).data());
    std::copy_n(&d.actions[src * act_dim_], act_dim_, out->actions.row(dst).data());
    out->rewards(dst, 0) = d.rewards[src];
  }
}

void DtSegmentSampler::SetContexts(int task, nn::RowMatrix z) {
  Task& t = tasks_.at(task);
  if (z.rows() != t.data->size() || z.cols() != config_.context_dim)
    throw Error("meta-dt: contexts of task " + std::to_string(task) + " must be (" +
                std::to_string(t.data->size()) + " x " + std::to_string(config_.context_dim) +
                ")");
  t.z = std::move(z);
}

bool DtSegmentSampler::HasContexts() const {
  for (const Task& t : tasks_)
    if (t.z.rows() == 0) return false;
  return true;
}

void DtSegmentSampler::SetPromptErrors(int task, std::span<const float> errors) {
  Task& t = tasks_.at(task);
  APB_CHECK(static_cast<int64_t>(errors.size()) == t.data->size());
  const int64_t h = config_.context_horizon, k = config_.prompt_length;
  t.prompt_cdf.assign(t.top.size(), {});
  for (size_t i = 0; i < t.top.size(); ++i) {
    const int64_t begin = EpisodeBegin(task, t.top[i]), len = EpisodeEnd(task, t.top[i]) - begin;
    if (len < h + k) continue;  // FillPrompt's fallback: start 0
    std::vector<double>& cdf = t.prompt_cdf[i];
    double acc = 0;
    for (int64_t s = h; s <= len - k; ++s) {
      double w = 0;
      for (int64_t j = 0; j < k; ++j) w += std::abs(errors[begin + s + j]);
      cdf.push_back(acc += w);
    }
    if (!(acc > 0) || !std::isfinite(acc)) cdf.clear();  // no usable weights: uniform
  }
}

void DtSegmentSampler::CopySteps(const Task& t, int64_t row, int64_t len, int64_t r0,
                                 DtBatch* out) const {
  const storage::Dataset& d = *t.data;
  const int64_t e_begin = t.bounds[std::upper_bound(t.bounds.begin(), t.bounds.end(), row) -
                                   t.bounds.begin() - 1];
  for (int64_t j = 0; j < len; ++j) {
    const int64_t src = row + j, dst = r0 + j;
    for (int64_t c = 0; c < state_dim_; ++c)
      out->states(dst, c) = (d.observations[src * state_dim_ + c] - mean_[c]) / std_[c];
    std::copy_n(&d.actions[src * act_dim_], act_dim_, out->actions.row(dst).data());
    out->returns_to_go(dst, 0) = static_cast<float>(t.rtg[src] / config_.return_scale);
    out->timesteps[dst] =
        static_cast<int32_t>(std::min(src - e_begin, config_.max_timestep - 1));
    out->mask[dst] = 1;
    if (t.z.rows() > 0 && out->contexts.cols() == t.z.cols())
      out->contexts.row(dst) = t.z.row(src);
  }
}

void DtSegmentSampler::FillSegment(int task, int64_t row, int64_t b, DtBatch* out) const {
  const Task& t = tasks_.at(task);
  const int64_t K = out->steps;
  const int64_t len = std::min(K, EpisodeEnd(task, EpisodeOf(task, row)) - row);
  out->task[b] = task;
  const int64_t r0 = b * K;
  for (int64_t j = 0; j < K - len; ++j) {  // padding: zeros, mask 0
    out->states.row(r0 + j).setZero();
    out->actions.row(r0 + j).setZero();
    out->contexts.row(r0 + j).setZero();
    out->returns_to_go(r0 + j, 0) = 0;
    out->timesteps[r0 + j] = 0;
    out->mask[r0 + j] = 0;
  }
  CopySteps(t, row, len, r0 + K - len, out);
}

void DtSegmentSampler::SampleSegments(int64_t batch, Rng& rng, DtBatch* out) const {
  out->Resize(batch, config_.horizon, state_dim_, config_.context_dim, act_dim_);
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t i = static_cast<int64_t>(rng.Below(segment_offsets_.back()));
    const int task = static_cast<int>(
        std::upper_bound(segment_offsets_.begin(), segment_offsets_.end(), i) -
        segment_offsets_.begin() - 1);
    FillSegment(task, i - segment_offsets_[task], b, out);
  }
}

void DtSegmentSampler::FillPrompt(int task, int64_t e, int64_t row, int64_t b,
                                  DtBatch* out) const {
  FillSegment(task, row, b, out);  // k steps, ending early at the episode's end
  APB_CHECK(EpisodeOf(task, row) == e);
}

void DtSegmentSampler::SamplePrompts(const DtBatch& segments, Rng& rng, DtBatch* out) const {
  const int64_t k = config_.prompt_length, h = config_.context_horizon;
  APB_CHECK(k > 0);
  out->Resize(segments.batch, k, state_dim_, config_.context_dim, act_dim_);
  for (int64_t b = 0; b < segments.batch; ++b) {
    const int task = segments.task[b];
    const Task& t = tasks_[task];
    const size_t pick = rng.Below(t.top.size());
    const int64_t e = t.top[pick], begin = EpisodeBegin(task, e);
    const int64_t len = EpisodeEnd(task, e) - begin;
    int64_t start = 0;
    if (len >= h + k) {
      const std::vector<double>* cdf = t.prompt_cdf.empty() ? nullptr : &t.prompt_cdf[pick];
      if (cdf != nullptr && !cdf->empty()) {
        const double u = rng.Uniform() * cdf->back();
        start = h + (std::upper_bound(cdf->begin(), cdf->end(), u) - cdf->begin());
        start = std::min(start, len - k);
      } else {
        start = h + static_cast<int64_t>(rng.Below(len - k - h + 1));
      }
    }
    FillPrompt(task, e, begin + start, b, out);
  }
  out->contexts.setZero();  // prompts carry no z
}

}  // namespace apb::rl
