#include "rl/algos/meta_dt.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <limits>

#include "common/error.h"
#include "rl/checkpoint_io.h"
#include "storage/hdf5.h"
#include "storage/hdf5_append.h"
#include "storage/hdf5_atomic.h"
#include "storage/param_checkpoint.h"

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

// Streams of one seed: the world model's init and minibatches, the transformer's.
constexpr uint64_t kWorldModelStream = 0x3e7a'd700'0001ULL;
constexpr uint64_t kTransformerStream = 0x3e7a'd700'0002ULL;

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

}  // namespace

DtSegmentConfig SegmentConfig(const MetaDtWorldModelConfig& wm, const MetaDtTransformerConfig& dt,
                              int64_t max_timestep) {
  return {.horizon = dt.horizon,
          .prompt_length = dt.prompt_length,
          .context_horizon = wm.context_horizon,
          .max_timestep = max_timestep,
          .return_scale = dt.return_scale,
          .context_dim = wm.context_dim};
}

int64_t LongestEpisode(const std::vector<const storage::Dataset*>& tasks) {
  int64_t longest = 1;
  for (const storage::Dataset* d : tasks)
    for (size_t e = 0; e < d->episode_starts.size(); ++e) {
      const int64_t end = e + 1 < d->episode_starts.size() ? d->episode_starts[e + 1] : d->size();
      longest = std::max(longest, end - d->episode_starts[e]);
    }
  return longest;
}

nn::DecisionTransformerConfig MakeTransformerConfig(const MetaDtTransformerConfig& dt,
                                                    int64_t state_dim, int64_t act_dim,
                                                    int64_t context_dim, int64_t max_timestep) {
  nn::DecisionTransformerConfig c;
  c.state_dim = state_dim;
  c.act_dim = act_dim;
  c.context_dim = context_dim;
  c.horizon = dt.horizon;
  c.prompt_length = dt.prompt_length;
  c.max_timestep = max_timestep;
  c.transformer = {.dim = dt.dim,
                   .num_layers = static_cast<int>(dt.layers),
                   .mlp_dim = dt.mlp_dim,
                   .dropout = static_cast<float>(dt.dropout)};
  c.Validate();
  return c;
}

// ---- stage 1 ----

WorldModelLearner::WorldModelLearner(const MetaDtWorldModelConfig& config,
                                     const DtSegmentSampler& data, uint64_t seed)
    : config_(config),
      data_(data),
      model_(params_, "world_model", config, data.state_dim(), data.act_dim(),
             params_.AddGroup("world_model")),
      rng_(seed, kWorldModelStream) {
  if (data.config().context_horizon != config.context_horizon)
    throw Error("meta-dt: the segment sampler's context_horizon differs from the world model's");
  params_.Allocate();
  model_.Init(rng_);
  adam_ = std::make_unique<nn::Adam>(
      params_, nn::AdamConfig{.learning_rate = static_cast<float>(config.learning_rate)});
  cache_ = model_.MakeCache(config.batch);
}

double WorldModelLearner::Update() {
  const auto t0 = Clock::now();
  SampleWorldModelBatch(data_, config_.batch, config_.decode_state, rng_, &batch_);
  const double loss = WorldModelStep(model_, params_, batch_, *adam_, cache_);
  seconds_ += Since(t0);
  return loss;
}

// Checkpoint: <group>/nn/world_model (with Adam), <group>/rng (4).
void WorldModelLearner::Save(h5::File& f, const std::string& g) const {
  nn::ParamSet& params = const_cast<nn::ParamSet&>(params_);  // only read
  const storage::CheckpointEntry entries[] = {{g + "/nn/world_model", &params, adam_.get()}};
  storage::WriteCheckpointEntries(f, entries);
  WriteVector(f, g + "/rng", PackStates(std::span<const Rng>(&rng_, 1)));
}

void WorldModelLearner::Load(const h5::File& f, const std::string& g) {
  const auto rng = ReadVector<uint64_t>(f, g + "/rng", {4});
  const storage::CheckpointEntry entries[] = {{g + "/nn/world_model", &params_, adam_.get()}};
  storage::ReadCheckpointEntries(f, entries);
  UnpackStates(rng, std::span<Rng>(&rng_, 1));
}

void WorldModelLearner::SaveModel(const std::string& path) const {
  nn::ParamSet& params = const_cast<nn::ParamSet&>(params_);  // only read
  const storage::CheckpointEntry entries[] = {{"world_model", &params, nullptr}};
  h5::CreateAtomically(path, [&](h5::File& f) {
    storage::WriteCheckpointHeader(f);
    storage::WriteCheckpointEntries(f, entries);
    // what the tensors' shapes do not tell: the window the encoder was trained on
    f.WriteAttribute("/", "context_horizon", config_.context_horizon);
  });
}

void LoadWorldModel(const std::string& path, const MetaDtWorldModelConfig& config,
                    nn::ParamSet& params) {
  if (!std::filesystem::exists(path))
    throw Error("meta-dt: --world-model " + path + " not found (apb meta-dt world-model writes it)");
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    if (f.ReadIntAttribute("/", "context_horizon") != config.context_horizon)
      f.Fail("/", "context_horizon differs from the preset's " +
                      std::to_string(config.context_horizon));
  }
  const storage::CheckpointEntry entries[] = {{"world_model", &params, nullptr}};
  storage::LoadCheckpoint(path, entries);
}

// ---- stage 2 ----

MetaDtLearner::MetaDtLearner(const MetaDtTransformerConfig& config, const DtSegmentSampler& data,
                             uint64_t seed)
    : config_(config),
      data_(data),
      group_(params_.AddGroup("decision_transformer")),
      model_(params_, "dt",
             MakeTransformerConfig(config, data.state_dim(), data.act_dim(),
                                   data.config().context_dim, data.config().max_timestep),
             group_),
      rng_(seed, kTransformerStream) {
  if (!data.HasContexts())
    throw Error("meta-dt: the datasets have no z yet (AttachContexts with the world model)");
  params_.Allocate();
  model_.Init(rng_);
  adam_ = std::make_unique<nn::Adam>(
      params_, nn::AdamConfig{.learning_rate = static_cast<float>(config.learning_rate),
                              .weight_decay = static_cast<float>(config.weight_decay)});
  train_ = {.learning_rate = static_cast<float>(config.learning_rate),
            .warmup_steps = config.warmup_steps,
            .grad_clip = static_cast<float>(config.grad_clip),
            .seed = seed};
  cache_ = model_.MakeCache(config.batch);
}

double MetaDtLearner::Update() {
  const auto t0 = Clock::now();
  data_.SampleSegments(config_.batch, rng_, &segments_);
  const bool prompted = config_.prompt_length > 0 && adam_->step(group_) > config_.warm_train;
  if (prompted) data_.SamplePrompts(segments_, rng_, &prompts_);
  const nn::DtSegment seg = segments_.View(), prompt = prompts_.View();
  const nn::DtStepStats s = nn::DtTrainStep(model_, params_, group_, seg,
                                            prompted ? &prompt : nullptr, seg.actions, train_,
                                            *adam_, cache_);
  seconds_ += Since(t0);
  return s.loss;
}

// Checkpoint: <group>/nn/decision_transformer (with Adam), <group>/rng (4).
void MetaDtLearner::Save(h5::File& f, const std::string& g) const {
  nn::ParamSet& params = const_cast<nn::ParamSet&>(params_);  // only read
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/decision_transformer", &params, adam_.get()}};
  storage::WriteCheckpointEntries(f, entries);
  WriteVector(f, g + "/rng", PackStates(std::span<const Rng>(&rng_, 1)));
}

void MetaDtLearner::Load(const h5::File& f, const std::string& g) {
  const auto rng = ReadVector<uint64_t>(f, g + "/rng", {4});
  const storage::CheckpointEntry entries[] = {
      {g + "/nn/decision_transformer", &params_, adam_.get()}};
  storage::ReadCheckpointEntries(f, entries);
  UnpackStates(rng, std::span<Rng>(&rng_, 1));
}

void MetaDtLearner::SaveModel(const std::string& path) const {
  nn::ParamSet& params = const_cast<nn::ParamSet&>(params_);  // only read
  const storage::CheckpointEntry entries[] = {{"decision_transformer", &params, nullptr}};
  std::vector<double> scales;
  for (int k = 0; k < data_.num_tasks(); ++k) {
    scales.push_back(data_.ReturnMin(k));
    scales.push_back(data_.ReturnMax(k));
  }
  const std::vector<float> mean(data_.state_mean().begin(), data_.state_mean().end());
  const std::vector<float> std(data_.state_std().begin(), data_.state_std().end());
  h5::CreateAtomically(path, [&](h5::File& f) {
    storage::WriteCheckpointHeader(f);
    storage::WriteCheckpointEntries(f, entries);
    WriteVector(f, "state_mean", mean);
    WriteVector(f, "state_std", std);
    WriteVector(f, "return_scale", scales, {static_cast<hsize_t>(data_.num_tasks()), 2});
    h5::WriteDoubleAttribute(f, "/", "return_scale", config_.return_scale);
    f.WriteAttribute("/", "horizon", config_.horizon);
    f.WriteAttribute("/", "prompt_length", config_.prompt_length);
    f.WriteAttribute("/", "max_timestep", data_.config().max_timestep);
  });
}

double LoadedMetaDt::MaxReturn() const {
  double best = -std::numeric_limits<double>::infinity();
  for (size_t i = 1; i < return_scale.size(); i += 2) best = std::max(best, return_scale[i]);
  return best;
}

LoadedMetaDt LoadMetaDtPolicy(const std::string& path, const MetaDtTransformerConfig& dt,
                              int64_t context_dim, int64_t act_dim) {
  if (!std::filesystem::exists(path))
    throw Error("meta-dt: --policy " + path + " not found (apb meta-dt train writes it)");
  LoadedMetaDt out;
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    h5::Shape shape;
    out.state_mean = f.ReadAll<float>("state_mean", &shape);
    out.state_std = f.ReadAll<float>("state_std", &shape);
    if (out.state_std.size() != out.state_mean.size())
      f.Fail("state_std", "its length differs from state_mean's");
    out.return_scale = f.ReadAll<double>("return_scale", &shape);
    if (shape.size() != 2 || shape[1] != 2 || shape[0] < 1)
      f.Fail("return_scale", "not (tasks x 2)");
    out.divisor = h5::ReadDoubleAttribute(f, "/", "return_scale");
    out.max_timestep = f.ReadIntAttribute("/", "max_timestep");
    if (f.ReadIntAttribute("/", "horizon") != dt.horizon ||
        f.ReadIntAttribute("/", "prompt_length") != dt.prompt_length)
      f.Fail("/", "horizon/prompt_length differ from the preset's");
  }
  const nn::DecisionTransformerConfig c =
      MakeTransformerConfig(dt, static_cast<int64_t>(out.state_mean.size()), act_dim, context_dim,
                            out.max_timestep);
  out.params = std::make_unique<nn::ParamSet>();
  out.model = std::make_unique<nn::DecisionTransformer>(*out.params, "dt", c,
                                                        out.params->AddGroup("decision_transformer"));
  out.params->Allocate();
  const storage::CheckpointEntry entries[] = {{"decision_transformer", out.params.get(), nullptr}};
  storage::LoadCheckpoint(path, entries);
  return out;
}

}  // namespace apb::rl
