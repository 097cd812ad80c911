#include "rl/algos/varibad_encoder.h"

#include <algorithm>

namespace apb::rl {
namespace {

using nn::Activation;

// Copies the (rows x w) output of one embedding into columns [col, col + w) of dst, or back.
void CopyColumns(const float* src, int64_t rows, int64_t w, float* dst, int64_t ld, int64_t col) {
  for (int64_t r = 0; r < rows; ++r) std::copy_n(src + r * w, w, dst + r * ld + col);
}
void TakeColumns(const float* src, int64_t rows, int64_t ld, int64_t col, int64_t w, float* dst) {
  for (int64_t r = 0; r < rows; ++r) std::copy_n(src + r * ld + col, w, dst + r * w);
}

}  // namespace

VaribadEncoder::VaribadEncoder(nn::ParamSet& params, const std::string& name,
                               const VaribadEncoderConfig& config, int obs_dim, int act_dim,
                               int group)
    : config_(config),
      embed_total_(config.action_embed + config.state_embed + config.reward_embed),
      emb_a_(params, name + ".emb_a", 1, {act_dim, config.action_embed}, Activation::kRelu,
             Activation::kRelu, group),
      emb_s_(params, name + ".emb_s", 1, {obs_dim, config.state_embed}, Activation::kRelu,
             Activation::kRelu, group),
      emb_r_(params, name + ".emb_r", 1, {1, config.reward_embed}, Activation::kRelu,
             Activation::kRelu, group),
      gru_(params, name + ".gru", embed_total_, config.hidden, group),
      heads_(params, name + ".heads", 1, {config.hidden, 2 * config.latent}, Activation::kNone,
             Activation::kNone, group) {}

void VaribadEncoder::Init(Rng& rng) {
  emb_a_.InitFanInUniform(0, rng);
  emb_s_.InitFanInUniform(0, rng);
  emb_r_.InitFanInUniform(0, rng);
  gru_.InitOrthogonal(rng);
  heads_.InitFanInUniform(0, rng);
}

VaribadEncoderCache VaribadEncoder::MakeCache(int64_t max_steps, int64_t max_batch) const {
  VaribadEncoderCache c;
  const int64_t rows = max_steps * max_batch, all = (max_steps + 1) * max_batch;
  c.emb_a = emb_a_.MakeCache(rows);
  c.emb_s = emb_s_.MakeCache(rows);
  c.emb_r = emb_r_.MakeCache(rows);
  c.gru = gru_.MakeCache(max_steps, max_batch);
  c.heads = heads_.MakeCache(all);
  c.emb.setZero(rows, embed_total_);
  c.states.setZero(all, config_.hidden);
  c.d_states.setZero(all, config_.hidden);
  c.d_emb.setZero(rows, embed_total_);
  c.d_part.setZero(rows, std::max({config_.action_embed, config_.state_embed,
                                   config_.reward_embed}));
  return c;
}

void VaribadEncoder::Embed(nn::ConstMatrixView action, nn::ConstMatrixView reward,
                           nn::ConstMatrixView next_obs, int64_t rows,
                           VaribadEncoderCache& cache) const {
  // the reference's order: [actions, states, rewards]
  int64_t col = 0;
  for (auto [mlp, x, c] : {std::tuple{&emb_a_, action, &cache.emb_a},
                           std::tuple{&emb_s_, next_obs, &cache.emb_s},
                           std::tuple{&emb_r_, reward, &cache.emb_r}}) {
    mlp->Forward(x, rows, *c);
    CopyColumns(mlp->Output(*c, rows).data, rows, mlp->out_dim(), cache.emb.data(), embed_total_,
                col);
    col += mlp->out_dim();
  }
}

void VaribadEncoder::Forward(nn::ConstMatrixView action, nn::ConstMatrixView reward,
                             nn::ConstMatrixView next_obs, int64_t steps,
                             VaribadEncoderCache& cache) const {
  const int64_t rows = action.rows, batch = rows / steps;
  if (batch * steps != rows || batch > cache.gru.max_batch || steps > cache.gru.max_steps) {
    throw Error("varibad: encoder input of " + std::to_string(rows) + " rows for " +
                std::to_string(steps) + " steps does not fit its cache");
  }
  Embed(action, reward, next_obs, rows, cache);
  cache.states.topRows(batch).setZero();
  gru_.Forward(nn::TopRows(cache.emb, rows), steps, nn::TopRows(cache.states, batch), {},
               cache.gru);
  cache.states.middleRows(batch, rows) = cache.gru.h.topRows(rows);
  heads_.Forward(nn::TopRows(cache.states, rows + batch), rows + batch, cache.heads);
}

nn::ConstMatrixView VaribadEncoder::Beliefs(const VaribadEncoderCache& cache, int64_t steps,
                                            int64_t batch) const {
  return heads_.Output(cache.heads, (steps + 1) * batch);
}

void VaribadEncoder::Backward(nn::ConstMatrixView action, nn::ConstMatrixView reward,
                              nn::ConstMatrixView next_obs, int64_t steps,
                              nn::ConstMatrixView d_beliefs, int64_t truncate,
                              VaribadEncoderCache& cache) {
  const int64_t rows = action.rows, batch = rows / steps, all = rows + batch;
  nn::CheckShape("varibad encoder d_beliefs", d_beliefs, all, 2 * config_.latent);
  nn::MatrixView d_states = nn::TopRows(cache.d_states, all);
  heads_.Backward(nn::TopRows(cache.states, all), d_beliefs, all, cache.heads, 1.0f, true,
                  &d_states);
  nn::MatrixView d_emb = nn::TopRows(cache.d_emb, rows);
  const nn::ConstMatrixView d_out{cache.d_states.data() + batch * config_.hidden, rows,
                                  config_.hidden};
  gru_.Backward(nn::TopRows(cache.emb, rows), steps, d_out, {}, truncate, cache.gru, 1.0f, true,
                &d_emb, nullptr);
  int64_t col = 0;
  for (auto [mlp, x, c] : {std::tuple{&emb_a_, action, &cache.emb_a},
                           std::tuple{&emb_s_, next_obs, &cache.emb_s},
                           std::tuple{&emb_r_, reward, &cache.emb_r}}) {
    const int64_t w = mlp->out_dim();
    TakeColumns(cache.d_emb.data(), rows, embed_total_, col, w, cache.d_part.data());
    mlp->Backward(x, {cache.d_part.data(), rows, w}, rows, *c, 1.0f, true, nullptr);
    col += w;
  }
}

void VaribadEncoder::Step(nn::ConstMatrixView action, nn::ConstMatrixView reward,
                          nn::ConstMatrixView next_obs, nn::MatrixView hidden,
                          nn::MatrixView belief, VaribadEncoderCache& cache) const {
  const int64_t batch = hidden.rows;
  nn::CheckShape("varibad encoder belief", belief, batch, 2 * config_.latent);
  Embed(action, reward, next_obs, batch, cache);
  gru_.Step(nn::TopRows(cache.emb, batch), {}, hidden, cache.gru);
  heads_.Forward(nn::ConstMatrixView(hidden), batch, cache.heads);
  std::copy_n(heads_.Output(cache.heads, batch).data, batch * 2 * config_.latent, belief.data);
}

void VaribadEncoder::Prior(nn::MatrixView belief) const {
  nn::CheckShape("varibad encoder prior", belief, belief.rows, 2 * config_.latent);
  const float* bias = heads_.layer(0).Bias(0);
  for (int64_t r = 0; r < belief.rows; ++r) std::copy_n(bias, 2 * config_.latent, belief.Row(r));
}

}  // namespace apb::rl
