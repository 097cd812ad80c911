#include "rl/algos/meta_dt_world_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "common/error.h"
#include "nn/concat.h"
#include "nn/grad_clip.h"

namespace apb::rl {
namespace {

using nn::Activation;

int64_t DecoderIn(const MetaDtWorldModelConfig& c, int64_t ds, int64_t da) {
  return c.decode_state ? ds + da + c.context_dim : 2 * ds + da + c.context_dim;
}

}  // namespace

MetaDtWorldModel::MetaDtWorldModel(nn::ParamSet& params, const std::string& name,
                                   const MetaDtWorldModelConfig& config, int64_t state_dim,
                                   int64_t act_dim, int group)
    : config_(config),
      state_dim_(state_dim),
      act_dim_(act_dim),
      group_(group),
      emb_s_(params, name + ".emb_s", 1, {state_dim, config.embed}, Activation::kRelu,
             Activation::kRelu, group),
      emb_a_(params, name + ".emb_a", 1, {act_dim, config.embed}, Activation::kRelu,
             Activation::kRelu, group),
      emb_r_(params, name + ".emb_r", 1, {1, config.embed}, Activation::kRelu, Activation::kRelu,
             group),
      gru_(params, name + ".gru", 3 * config.embed, config.hidden, group),
      head_(params, name + ".head", 1, {config.hidden, config.context_dim}, Activation::kNone,
            Activation::kNone, group),
      decoder_(params, name + ".decoder", 1,
               {DecoderIn(config, state_dim, act_dim), config.hidden, config.hidden,
                config.decode_state ? state_dim : 1},
               Activation::kRelu, Activation::kNone, group) {}

void MetaDtWorldModel::Init(Rng& rng) {
  emb_s_.InitFanInUniform(0, rng);
  emb_a_.InitFanInUniform(0, rng);
  emb_r_.InitFanInUniform(0, rng);
  gru_.InitPyTorchDefault(rng);
  head_.InitFanInUniform(0, rng);
  decoder_.InitFanInUniform(0, rng);
}

WorldModelCache MetaDtWorldModel::MakeCache(int64_t max_batch) const {
  WorldModelCache c;
  const int64_t h = config_.context_horizon, rows = h * max_batch, e = config_.embed;
  c.max_batch = max_batch;
  c.emb_s = emb_s_.MakeCache(rows);
  c.emb_a = emb_a_.MakeCache(rows);
  c.emb_r = emb_r_.MakeCache(rows);
  c.emb.setZero(rows, 3 * e);
  c.gru = gru_.MakeCache(h, max_batch);
  c.h0.setZero(max_batch, config_.hidden);
  c.head = head_.MakeCache(max_batch);
  c.dec_in.setZero(max_batch, decoder_.in_dim());
  c.decoder = decoder_.MakeCache(max_batch);
  c.d_pred.setZero(max_batch, decoder_.out_dim());
  c.d_dec_in.setZero(max_batch, decoder_.in_dim());
  c.d_z.setZero(max_batch, config_.context_dim);
  c.d_last.setZero(max_batch, config_.hidden);
  c.d_h.setZero(rows, config_.hidden);
  c.d_emb.setZero(rows, 3 * e);
  c.d_part.setZero(rows, e);
  return c;
}

void MetaDtWorldModel::Encode(const ContextWindows& w, int64_t batch,
                              WorldModelCache& cache) const {
  const int64_t h = config_.context_horizon, rows = h * batch;
  if (batch < 1 || batch > cache.max_batch)
    throw Error("meta-dt world model: batch of " + std::to_string(batch) +
                " does not fit its cache of " + std::to_string(cache.max_batch));
  nn::CheckShape("meta-dt world model window states", nn::View(w.states), rows, state_dim_);
  nn::CheckShape("meta-dt world model window actions", nn::View(w.actions), rows, act_dim_);
  nn::CheckShape("meta-dt world model window rewards", nn::View(w.rewards), rows, 1);
  cache.batch = batch;
  emb_s_.Forward(nn::View(w.states), rows, cache.emb_s);
  emb_a_.Forward(nn::View(w.actions), rows, cache.emb_a);
  emb_r_.Forward(nn::View(w.rewards), rows, cache.emb_r);
  nn::ConcatColumns({emb_s_.Output(cache.emb_s, rows), emb_a_.Output(cache.emb_a, rows),
                     emb_r_.Output(cache.emb_r, rows)},
                    nn::TopRows(cache.emb, rows));
  gru_.Forward(nn::TopRows(cache.emb, rows), h, nn::TopRows(cache.h0, batch), {}, cache.gru);
  const nn::ConstMatrixView out = gru_.Output(cache.gru, rows);
  head_.Forward({out.Row((h - 1) * batch), batch, config_.hidden}, batch, cache.head);
}

nn::ConstMatrixView MetaDtWorldModel::Z(const WorldModelCache& cache) const {
  return head_.Output(cache.head, cache.batch);
}

void MetaDtWorldModel::Forward(const ContextWindows& w, nn::ConstMatrixView s,
                               nn::ConstMatrixView a, nn::ConstMatrixView s_next,
                               WorldModelCache& cache) const {
  const int64_t b = s.rows;
  Encode(w, b, cache);
  nn::CheckShape("meta-dt world model s", s, b, state_dim_);
  nn::CheckShape("meta-dt world model a", a, b, act_dim_);
  if (config_.decode_state) {
    nn::ConcatColumns({s, a, Z(cache)}, nn::TopRows(cache.dec_in, b));
  } else {
    nn::CheckShape("meta-dt world model s'", s_next, b, state_dim_);
    nn::ConcatColumns({s, a, s_next, Z(cache)}, nn::TopRows(cache.dec_in, b));
  }
  decoder_.Forward(nn::TopRows(cache.dec_in, b), b, cache.decoder);
}

nn::ConstMatrixView MetaDtWorldModel::Prediction(const WorldModelCache& cache) const {
  return decoder_.Output(cache.decoder, cache.batch);
}

double MetaDtWorldModel::Loss(nn::ConstMatrixView target, WorldModelCache& cache) const {
  const nn::ConstMatrixView p = Prediction(cache);
  nn::CheckShape("meta-dt world model target", target, p.rows, p.cols);
  const int64_t n = p.rows * p.cols;
  double loss = 0;
  for (int64_t i = 0; i < n; ++i) {
    const float d = p.data[i] - target.data[i];
    loss += static_cast<double>(d) * d;
    cache.d_pred.data()[i] = 2.0f * d / static_cast<float>(n);
  }
  return loss / static_cast<double>(n);
}

void MetaDtWorldModel::Backward(const ContextWindows& w, nn::ConstMatrixView s,
                                nn::ConstMatrixView a, nn::ConstMatrixView s_next,
                                WorldModelCache& cache) {
  const int64_t b = cache.batch, h = config_.context_horizon, rows = h * b;
  nn::MatrixView d_in = nn::TopRows(cache.d_dec_in, b);
  decoder_.Backward(nn::TopRows(cache.dec_in, b), nn::TopRows(cache.d_pred, b), b, cache.decoder,
                    1.0f, true, &d_in);
  nn::MatrixView d_z = nn::TopRows(cache.d_z, b);
  if (config_.decode_state) {
    nn::SplitColumns(d_in, {nn::MatrixView{nullptr, b, state_dim_},
                            nn::MatrixView{nullptr, b, act_dim_}, d_z});
  } else {
    nn::SplitColumns(d_in, {nn::MatrixView{nullptr, b, state_dim_},
                            nn::MatrixView{nullptr, b, act_dim_},
                            nn::MatrixView{nullptr, b, state_dim_}, d_z});
  }
  // z reads only the last GRU step: the other steps' output gradients are zero
  const nn::ConstMatrixView out = gru_.Output(cache.gru, rows);
  nn::MatrixView d_last = nn::TopRows(cache.d_last, b);
  head_.Backward({out.Row((h - 1) * b), b, config_.hidden}, d_z, b, cache.head, 1.0f, true,
                 &d_last);
  nn::MatrixView d_h = nn::TopRows(cache.d_h, rows);
  std::fill_n(d_h.data, (h - 1) * b * config_.hidden, 0.0f);
  std::copy_n(d_last.data, b * config_.hidden, d_h.Row((h - 1) * b));
  nn::MatrixView d_emb = nn::TopRows(cache.d_emb, rows);
  gru_.Backward(nn::TopRows(cache.emb, rows), h, d_h, {}, 0, cache.gru, 1.0f, true, &d_emb,
                nullptr);
  const int64_t e = config_.embed;
  const nn::ConstMatrixView inputs[3] = {nn::View(w.states), nn::View(w.actions),
                                         nn::View(w.rewards)};
  nn::Mlp* embs[3] = {&emb_s_, &emb_a_, &emb_r_};
  nn::MlpCache* caches[3] = {&cache.emb_s, &cache.emb_a, &cache.emb_r};
  for (int k = 0; k < 3; ++k) {
    nn::MatrixView part = nn::TopRows(cache.d_part, rows);
    std::array<nn::MatrixView, 3> views{nn::MatrixView{nullptr, rows, e},
                                        nn::MatrixView{nullptr, rows, e},
                                        nn::MatrixView{nullptr, rows, e}};
    views[k] = part;
    nn::SplitColumns(d_emb, views);
    embs[k]->Backward(inputs[k], part, rows, *caches[k], 1.0f, true, nullptr);
  }
}

namespace {

// Row i of the batch from transition `row` of task: s, a, s' and the target.
void CopyTransition(const storage::Dataset& d, int64_t row, int64_t i, bool decode_state,
                    WorldModelBatch* out) {
  const int64_t ds = d.info.obs_dim, da = d.info.act_dim;
  std::copy_n(&d.observations[row * ds], ds, out->s.row(i).data());
  std::copy_n(&d.actions[row * da], da, out->a.row(i).data());
  std::copy_n(&d.next_observations[row * ds], ds, out->s_next.row(i).data());
  if (decode_state)
    out->target.row(i) = out->s_next.row(i);
  else
    out->target(i, 0) = d.rewards[row];
}

void ResizeBatch(const DtSegmentSampler& data, int64_t b, bool decode_state,
                 WorldModelBatch* out) {
  out->s.setZero(b, data.state_dim());
  out->a.setZero(b, data.act_dim());
  out->s_next.setZero(b, data.state_dim());
  out->target.setZero(b, decode_state ? data.state_dim() : 1);
}

}  // namespace

void TaskWorldModelBatch(const DtSegmentSampler& data, int task, std::span<const int64_t> rows,
                         bool decode_state, WorldModelBatch* out) {
  const int64_t b = static_cast<int64_t>(rows.size());
  ResizeBatch(data, b, decode_state, out);
  for (int64_t i = 0; i < b; ++i)
    CopyTransition(data.dataset(task), rows[i], i, decode_state, out);
  data.Windows(task, rows, &out->windows);
}

void SampleWorldModelBatch(const DtSegmentSampler& data, int64_t batch, bool decode_state,
                           Rng& rng, WorldModelBatch* out) {
  // (task, row) pairs uniform over all transitions, then each row's window
  int64_t total = 0;
  for (int k = 0; k < data.num_tasks(); ++k) total += data.dataset(k).size();
  ResizeBatch(data, batch, decode_state, out);
  const int64_t h = data.config().context_horizon;
  out->windows.states.resize(h * batch, data.state_dim());  // FillWindow writes every row
  out->windows.actions.resize(h * batch, data.act_dim());
  out->windows.rewards.resize(h * batch, 1);
  for (int64_t i = 0; i < batch; ++i) {
    int64_t r = static_cast<int64_t>(rng.Below(total));
    int task = 0;
    while (r >= data.dataset(task).size()) r -= data.dataset(task++).size();
    CopyTransition(data.dataset(task), r, i, decode_state, out);
    data.FillWindow(task, r, i, batch, &out->windows);
  }
}

double WorldModelStep(MetaDtWorldModel& model, nn::ParamSet& params, const WorldModelBatch& b,
                      nn::Adam& adam, WorldModelCache& cache) {
  model.Forward(b.windows, nn::View(b.s), nn::View(b.a), nn::View(b.s_next), cache);
  const double loss = model.Loss(nn::View(b.target), cache);
  params.ZeroGrad();
  model.Backward(b.windows, nn::View(b.s), nn::View(b.a), nn::View(b.s_next), cache);
  const int groups[] = {model.group()};
  nn::ClipGradNorm(static_cast<float>(model.config().grad_clip), groups, params);
  adam.Step(params);
  return loss;
}

void AttachContexts(const MetaDtWorldModel& model, WorldModelCache& cache,
                    DtSegmentSampler& data) {
  const bool decode_state = model.config().decode_state;
  WorldModelBatch b;
  std::vector<int64_t> rows;
  for (int k = 0; k < data.num_tasks(); ++k) {
    const int64_t n = data.dataset(k).size();
    nn::RowMatrix z(n, model.config().context_dim);
    std::vector<float> errors(n);
    for (int64_t r0 = 0; r0 < n; r0 += cache.max_batch) {
      const int64_t m = std::min(cache.max_batch, n - r0);
      rows.resize(m);
      for (int64_t i = 0; i < m; ++i) rows[i] = r0 + i;
      TaskWorldModelBatch(data, k, rows, decode_state, &b);
      model.Forward(b.windows, nn::View(b.s), nn::View(b.a), nn::View(b.s_next), cache);
      const nn::ConstMatrixView zs = model.Z(cache), p = model.Prediction(cache);
      std::copy_n(zs.data, m * zs.cols, z.row(r0).data());
      for (int64_t i = 0; i < m; ++i) {
        double e = 0;
        for (int64_t c = 0; c < p.cols; ++c) e += std::abs(p.Row(i)[c] - b.target(i, c));
        errors[r0 + i] = static_cast<float>(e);
      }
    }
    data.SetContexts(k, std::move(z));
    data.SetPromptErrors(k, errors);
  }
}

}  // namespace apb::rl
