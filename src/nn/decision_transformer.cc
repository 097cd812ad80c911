#include "nn/decision_transformer.h"

#include <algorithm>
#include <string>

#include "nn/activation.h"
#include "nn/concat.h"

namespace apb::nn {
namespace {

constexpr uint64_t kEmbedDropoutSite = 1000;  // apart from the transformer's per-layer sites

MatrixView Rows(RowMatrix& m, int64_t rows, int64_t cols) { return {m.data(), rows, cols}; }
ConstMatrixView Rows(const RowMatrix& m, int64_t rows, int64_t cols) {
  return {m.data(), rows, cols};
}

// out row 3 r + j = kind j's row r (R̂, s, a), for rows r of width `dim`.
void Interleave(const RowMatrix& r, const RowMatrix& s, const RowMatrix& a, int64_t rows,
                int64_t dim, float* out) {
  for (int64_t i = 0; i < rows; ++i) {
    std::copy_n(r.data() + i * dim, dim, out + (3 * i) * dim);
    std::copy_n(s.data() + i * dim, dim, out + (3 * i + 1) * dim);
    std::copy_n(a.data() + i * dim, dim, out + (3 * i + 2) * dim);
  }
}

// The inverse of Interleave, into the three kinds' gradient buffers.
void Deinterleave(const float* in, int64_t rows, int64_t dim, RowMatrix& r, RowMatrix& s,
                  RowMatrix& a) {
  for (int64_t i = 0; i < rows; ++i) {
    std::copy_n(in + (3 * i) * dim, dim, r.data() + i * dim);
    std::copy_n(in + (3 * i + 1) * dim, dim, s.data() + i * dim);
    std::copy_n(in + (3 * i + 2) * dim, dim, a.data() + i * dim);
  }
}

}  // namespace

void DecisionTransformerConfig::Validate() const {
  auto positive = [](const char* field, int64_t v) {
    if (v <= 0) {
      throw Error(std::string("nn: decision transformer ") + field + " must be positive, got " +
                  std::to_string(v));
    }
  };
  positive("state_dim", state_dim);
  positive("act_dim", act_dim);
  positive("context_dim", context_dim);
  positive("horizon", horizon);
  positive("max_timestep", max_timestep);
  if (prompt_length < 0) {
    throw Error("nn: decision transformer prompt_length must be >= 0, got " +
                std::to_string(prompt_length));
  }
  transformer.Validate();
}

DecisionTransformer::DecisionTransformer(ParamSet& params, const std::string& name,
                                         const DecisionTransformerConfig& config, int group)
    : config_((config.Validate(), config)),
      embed_return_(params, name + ".embed_return", 1, 1, config.transformer.dim, group),
      embed_action_(params, name + ".embed_action", 1, config.act_dim, config.transformer.dim,
                    group),
      state_encoder_(params, name + ".state_encoder", 1, config.state_dim, config.context_dim,
                     group),
      embed_state_(params, name + ".embed_state", 1, 2 * config.context_dim,
                   config.transformer.dim, group),
      embed_timestep_(params, name + ".embed_timestep", config.max_timestep,
                      config.transformer.dim, group),
      embed_ln_(params, name + ".embed_ln", config.transformer.dim, group),
      transformer_(params, name + ".transformer", config.transformer, group),
      predict_action_(params, name + ".predict_action", 1, config.transformer.dim,
                      config.act_dim, group) {
  const int64_t c = config.transformer.dim;
  if (config.prompt_length > 0) {
    prompt_.emplace(PromptLayers{
        StackedAffine(params, name + ".prompt_embed_return", 1, 1, c, group),
        StackedAffine(params, name + ".prompt_embed_action", 1, config.act_dim, c, group),
        StackedAffine(params, name + ".prompt_embed_state", 1, config.state_dim, c, group),
        Embedding(params, name + ".prompt_embed_timestep", config.max_timestep, c, group)});
  }
}

DtCache DecisionTransformer::MakeCache(int64_t max_batch) const {
  const int64_t c = config_.transformer.dim, bk = max_batch * config_.horizon;
  const int64_t bp = max_batch * config_.prompt_length;
  const int64_t seq_len = 3 * (config_.horizon + config_.prompt_length);
  const int64_t rows = max_batch * seq_len;
  DtCache k;
  k.max_batch = max_batch;
  k.s_enc.resize(bk, config_.context_dim);
  k.cat.resize(bk, 2 * config_.context_dim);
  k.d_cat.resize(bk, 2 * config_.context_dim);
  for (RowMatrix* m : {&k.e_r, &k.e_s, &k.e_a, &k.state_h}) m->resize(bk, c);
  for (RowMatrix* m : {&k.tokens, &k.tokens_ln, &k.d_tokens}) m->resize(3 * bk, c);
  k.ln_stats = embed_ln_.MakeCache(3 * bk);
  for (RowMatrix* m : {&k.p_r, &k.p_s, &k.p_a}) m->resize(std::max<int64_t>(bp, 1), c);
  for (RowMatrix* m : {&k.seq, &k.keep, &k.d_seq, &k.d_out}) m->resize(rows, c);
  k.seq_mask.resize(rows);
  k.transformer = transformer_.MakeCache(rows, seq_len);
  k.pred.resize(bk, config_.act_dim);
  k.d_pred.resize(bk, config_.act_dim);
  return k;
}

void DecisionTransformer::Init(Rng& rng) {
  for (StackedAffine* l : {&embed_return_, &embed_action_, &state_encoder_, &embed_state_,
                           &predict_action_})
    l->InitFanInUniform(0, rng);
  embed_timestep_.InitNormal(1.0f, rng);
  embed_ln_.InitDefault();
  if (prompt_) {
    for (StackedAffine* l : {&prompt_->embed_return, &prompt_->embed_action,
                             &prompt_->embed_state})
      l->InitFanInUniform(0, rng);
    prompt_->embed_timestep.InitNormal(1.0f, rng);
  }
  transformer_.InitGpt2(rng);
}

void DecisionTransformer::CheckSegment(const char* what, const DtSegment& seg, int64_t max_steps,
                                       int64_t batch, bool contexts) const {
  if (seg.batch != batch || seg.steps <= 0 || seg.steps > max_steps) {
    throw Error("nn: decision transformer " + std::string(what) + " of " +
                std::to_string(seg.batch) + " x " + std::to_string(seg.steps) +
                " steps, expected " + std::to_string(batch) + " sequences of 1 to " +
                std::to_string(max_steps) + " steps");
  }
  const int64_t n = seg.batch * seg.steps;
  // literal names: a passing check allocates nothing
  CheckShape(contexts ? "segment returns_to_go" : "prompt returns_to_go", seg.returns_to_go, n, 1);
  CheckShape(contexts ? "segment states" : "prompt states", seg.states, n, config_.state_dim);
  CheckShape(contexts ? "segment actions" : "prompt actions", seg.actions, n, config_.act_dim);
  if (contexts) CheckShape("segment contexts", seg.contexts, n, config_.context_dim);
  if (static_cast<int64_t>(seg.timesteps.size()) != n ||
      static_cast<int64_t>(seg.mask.size()) != n) {
    throw Error("nn: decision transformer " + std::string(what) + " timesteps/mask have " +
                std::to_string(seg.timesteps.size()) + "/" + std::to_string(seg.mask.size()) +
                " entries, expected " + std::to_string(n));
  }
}

void DecisionTransformer::EmbedMain(const DtSegment& seg, DtCache& k) const {
  const int64_t n = seg.batch * seg.steps, c = config_.transformer.dim;
  const int64_t zd = config_.context_dim;
  state_encoder_.Forward(seg.states, n, Rows(k.s_enc, n, zd));
  ConcatColumns({Rows(k.s_enc, n, zd), seg.contexts}, Rows(k.cat, n, 2 * zd));
  embed_state_.Forward(Rows(k.cat, n, 2 * zd), n, Rows(k.e_s, n, c));
  embed_return_.Forward(seg.returns_to_go, n, Rows(k.e_r, n, c));
  embed_action_.Forward(seg.actions, n, Rows(k.e_a, n, c));
  for (RowMatrix* e : {&k.e_r, &k.e_s, &k.e_a})
    embed_timestep_.AddForward(seg.timesteps, Rows(*e, n, c));
  Interleave(k.e_r, k.e_s, k.e_a, n, c, k.tokens.data());
  embed_ln_.Forward(Rows(k.tokens, 3 * n, c), Rows(k.tokens_ln, 3 * n, c), k.ln_stats);
}

void DecisionTransformer::EmbedPrompt(const DtSegment& p, DtCache& k) const {
  const int64_t n = p.batch * p.steps, c = config_.transformer.dim;
  prompt_->embed_state.Forward(p.states, n, Rows(k.p_s, n, c));
  prompt_->embed_return.Forward(p.returns_to_go, n, Rows(k.p_r, n, c));
  prompt_->embed_action.Forward(p.actions, n, Rows(k.p_a, n, c));
  for (RowMatrix* e : {&k.p_r, &k.p_s, &k.p_a})
    prompt_->embed_timestep.AddForward(p.timesteps, Rows(*e, n, c));
}

// seq: each sequence's 3k prompt tokens, then its 3K LayerNormed tokens; the mask likewise.
void DecisionTransformer::AssembleSequence(const DtSegment& seg, const DtSegment* prompt,
                                           DtCache& k) const {
  const int64_t c = config_.transformer.dim, K = seg.steps, P = k.prompt_steps;
  const int64_t T = 3 * (P + K);
  for (int64_t b = 0; b < seg.batch; ++b) {
    float* dst = k.seq.data() + b * T * c;
    uint8_t* mask = k.seq_mask.data() + b * T;
    for (int64_t t = 0; t < P; ++t) {
      const int64_t r = b * P + t;
      std::copy_n(k.p_r.data() + r * c, c, dst + (3 * t) * c);
      std::copy_n(k.p_s.data() + r * c, c, dst + (3 * t + 1) * c);
      std::copy_n(k.p_a.data() + r * c, c, dst + (3 * t + 2) * c);
      std::fill_n(mask + 3 * t, 3, prompt->mask[r]);
    }
    std::copy_n(k.tokens_ln.data() + b * 3 * K * c, 3 * K * c, dst + 3 * P * c);
    for (int64_t t = 0; t < K; ++t) std::fill_n(mask + 3 * (P + t), 3, seg.mask[b * K + t]);
  }
}

void DecisionTransformer::Forward(const DtSegment& seg, const DtSegment* prompt, bool training,
                                  uint64_t seed, DtCache& k) const {
  if (seg.batch <= 0 || seg.batch > k.max_batch) {
    throw Error("nn: decision transformer batch " + std::to_string(seg.batch) +
                " outside its cache's 1.." + std::to_string(k.max_batch));
  }
  CheckSegment("segment", seg, config_.horizon, seg.batch, true);
  if (prompt != nullptr) {
    if (!prompt_) throw Error("nn: decision transformer built with prompt_length 0 got a prompt");
    CheckSegment("prompt", *prompt, config_.prompt_length, seg.batch, false);
  }
  k.batch = seg.batch;
  k.steps = seg.steps;
  k.prompt_steps = prompt != nullptr ? prompt->steps : 0;
  k.training = training;
  k.seed = seed;
  const int64_t c = config_.transformer.dim, n = seg.batch * seg.steps;
  const AttentionShape shape{seg.batch, 3 * (k.prompt_steps + seg.steps), c};
  EmbedMain(seg, k);
  if (prompt != nullptr) EmbedPrompt(*prompt, k);
  AssembleSequence(seg, prompt, k);
  MatrixView seq = Rows(k.seq, shape.rows(), c);
  DropoutForward({config_.transformer.dropout, training},
                 DropoutSeed(seed, kEmbedDropoutSite, 0), seq, seq, Rows(k.keep, shape.rows(), c));
  transformer_.Forward(shape, seq, {k.seq_mask.data(), size_t(shape.rows())}, training,
                       DropoutSeed(seed, 0, 1), k.transformer);
  // the state token of each main step, then Linear + tanh
  ConstMatrixView out = transformer_.Output(k.transformer);
  for (int64_t b = 0; b < seg.batch; ++b)
    for (int64_t t = 0; t < seg.steps; ++t)
      std::copy_n(out.Row(b * shape.seq_len + 3 * (k.prompt_steps + t) + 1), c,
                  k.state_h.data() + (b * seg.steps + t) * c);
  MatrixView pred = Rows(k.pred, n, config_.act_dim);
  predict_action_.Forward(Rows(k.state_h, n, c), n, pred);
  ActivationForward(Activation::kTanh, n * config_.act_dim, pred.data, Exec::kParallel);
}

ConstMatrixView DecisionTransformer::Actions(const DtCache& k) const {
  return Rows(k.pred, k.batch * k.steps, config_.act_dim);
}

double DecisionTransformer::ActionLoss(const DtSegment& seg, ConstMatrixView target,
                                       DtCache& k) const {
  const int64_t n = k.batch * k.steps, da = config_.act_dim;
  CheckShape("decision transformer target actions", target, n, da);
  int64_t valid = 0;
  for (int64_t r = 0; r < n; ++r) valid += seg.mask[r] != 0;
  if (valid == 0) throw Error("nn: decision transformer loss over a batch with no valid step");
  const double inv = 1.0 / double(valid * da);
  double sum = 0;
  for (int64_t r = 0; r < n; ++r) {
    for (int64_t j = 0; j < da; ++j) {
      const double diff = seg.mask[r] ? double(k.pred(r, j)) - target.Row(r)[j] : 0.0;
      sum += diff * diff;
      k.d_pred(r, j) = static_cast<float>(2.0 * diff * inv);
    }
  }
  return sum * inv;
}

void DecisionTransformer::Backward(const DtSegment& seg, const DtSegment* prompt, DtCache& k) {
  const int64_t c = config_.transformer.dim, n = k.batch * k.steps, P = k.prompt_steps;
  const AttentionShape shape{k.batch, 3 * (P + k.steps), c};
  MatrixView d_pred = Rows(k.d_pred, n, config_.act_dim);
  ActivationBackward(Activation::kTanh, n * config_.act_dim, k.pred.data(), d_pred.data,
                     d_pred.data, Exec::kParallel);
  MatrixView d_state = Rows(k.e_s, n, c);  // e_s is free once the forward is done
  predict_action_.Backward(Rows(k.state_h, n, c), d_pred, n, 1.0f, true, &d_state);
  MatrixView d_out = Rows(k.d_out, shape.rows(), c);
  std::fill_n(d_out.data, shape.rows() * c, 0.0f);
  for (int64_t b = 0; b < k.batch; ++b)
    for (int64_t t = 0; t < k.steps; ++t)
      std::copy_n(d_state.Row(b * k.steps + t), c,
                  d_out.Row(b * shape.seq_len + 3 * (P + t) + 1));
  MatrixView d_seq = Rows(k.d_seq, shape.rows(), c);
  transformer_.Backward(Rows(k.seq, shape.rows(), c), d_out, k.transformer, d_seq);
  DropoutBackward({config_.transformer.dropout, k.training}, shape.rows() * c, k.keep.data(),
                  d_seq.data, d_seq.data);
  BackwardMain(seg, k);
  if (prompt != nullptr) BackwardPrompt(*prompt, k);
}

void DecisionTransformer::BackwardMain(const DtSegment& seg, DtCache& k) {
  const int64_t c = config_.transformer.dim, n = k.batch * k.steps, K = k.steps;
  const int64_t T = 3 * (k.prompt_steps + K), zd = config_.context_dim;
  // the main tokens' gradient, then embed_ln's
  for (int64_t b = 0; b < k.batch; ++b)
    std::copy_n(k.d_seq.data() + (b * T + 3 * k.prompt_steps) * c, 3 * K * c,
                k.tokens_ln.data() + b * 3 * K * c);  // tokens_ln reused as d(tokens_ln)
  embed_ln_.Backward(Rows(k.tokens, 3 * n, c), Rows(k.tokens_ln, 3 * n, c), k.ln_stats,
                     Rows(k.d_tokens, 3 * n, c));
  Deinterleave(k.d_tokens.data(), n, c, k.e_r, k.e_s, k.e_a);  // e_* reused as their gradients
  for (RowMatrix* e : {&k.e_r, &k.e_s, &k.e_a})
    embed_timestep_.Backward(seg.timesteps, Rows(*e, n, c));
  embed_return_.Backward(seg.returns_to_go, Rows(k.e_r, n, c), n, 1.0f, true, nullptr);
  embed_action_.Backward(seg.actions, Rows(k.e_a, n, c), n, 1.0f, true, nullptr);
  MatrixView d_cat = Rows(k.d_cat, n, 2 * zd);
  embed_state_.Backward(Rows(k.cat, n, 2 * zd), Rows(k.e_s, n, c), n, 1.0f, true, &d_cat);
  // z comes from the frozen world model: its columns' gradient is not needed
  SplitColumns(d_cat, {Rows(k.s_enc, n, zd), MatrixView{nullptr, n, zd}});
  state_encoder_.Backward(seg.states, Rows(k.s_enc, n, zd), n, 1.0f, true, nullptr);
}

void DecisionTransformer::BackwardPrompt(const DtSegment& p, DtCache& k) {
  const int64_t c = config_.transformer.dim, n = p.batch * p.steps, P = p.steps;
  const int64_t T = 3 * (P + k.steps);
  for (int64_t b = 0; b < p.batch; ++b)
    for (int64_t t = 0; t < P; ++t) {
      const float* src = k.d_seq.data() + (b * T + 3 * t) * c;
      const int64_t r = b * P + t;
      std::copy_n(src, c, k.p_r.data() + r * c);
      std::copy_n(src + c, c, k.p_s.data() + r * c);
      std::copy_n(src + 2 * c, c, k.p_a.data() + r * c);
    }
  for (RowMatrix* e : {&k.p_r, &k.p_s, &k.p_a})
    prompt_->embed_timestep.Backward(p.timesteps, Rows(*e, n, c));
  prompt_->embed_return.Backward(p.returns_to_go, Rows(k.p_r, n, c), n, 1.0f, true, nullptr);
  prompt_->embed_action.Backward(p.actions, Rows(k.p_a, n, c), n, 1.0f, true, nullptr);
  prompt_->embed_state.Backward(p.states, Rows(k.p_s, n, c), n, 1.0f, true, nullptr);
}

}  // namespace apb::nn
