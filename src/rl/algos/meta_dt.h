// Meta-DT's offline stages 1 and 2 (baselines.md §7.1) as learners of the loss-curve loop
// (rl/loss_curve_loop.h), on one dataset per training task (rl/dt_segments.h):
//  - WorldModelLearner: the world model (rl/algos/meta_dt_world_model.h) by MSE, Adam and
//    grad clipping on minibatches of transitions drawn over all tasks;
//  - MetaDtLearner: the frozen world model gives every transition its z (and every prompt
//    start its error weight), then the decision transformer (nn/decision_transformer.h) is
//    trained on K-step segments with nn::DtTrainStep (AdamW, linear warm-up, clip 0.25); the
//    k-step prompt of the segment's task is prepended after update warm_train (0-based)
//    (the reference's global_step > warm_train: updates 0..warm_train run without).
// What the test stage needs besides the weights travels in the model file: the state mean and
// std, and every training task's return scale [min, max].
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/config_fields.h"
#include "nn/adam.h"
#include "nn/decision_transformer.h"
#include "nn/dt_train_step.h"
#include "rl/algos/meta_dt_world_model.h"
#include "rl/dt_segments.h"
#include "rl/loss_curve_loop.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

// Stage 2's settings (Meta-DT cheetah-vel: baselines.md §7.2).
struct MetaDtTransformerConfig {
  int64_t horizon = 20;        // K
  int64_t prompt_length = 5;   // k; 0: no prompt
  int64_t dim = 128;
  int64_t layers = 3;
  int64_t mlp_dim = 512;
  double dropout = 0.1;
  int64_t batch = 128;
  double learning_rate = 5e-5;
  double weight_decay = 1e-4;
  int64_t warmup_steps = 10000;
  double grad_clip = 0.25;
  int64_t warm_train = 20000;  // the prompt is used from update warm_train + 1 on (0-based)
  double return_scale = 500.0;
  int64_t max_timestep = 0;    // timestep table size; 0: the datasets' longest episode
};

template <class V>
void VisitFields(MetaDtTransformerConfig& c, V& v) {
  v.Field("horizon", c.horizon, {.lo = 1, .hi = 10000});
  v.Field("prompt_length", c.prompt_length, {.lo = 0, .hi = 10000});
  v.Field("dim", c.dim, {.lo = 1, .hi = 8192});
  v.Field("layers", c.layers, {.lo = 1, .hi = 64});
  v.Field("mlp_dim", c.mlp_dim, {.lo = 1, .hi = 65536});
  v.Field("dropout", c.dropout, {.lo = 0, .hi = 0.99});
  v.Field("batch", c.batch, {.lo = 1, .hi = 1 << 20});
  v.Field("lr", c.learning_rate, {.lo = 0, .hi = 100});
  v.Field("weight_decay", c.weight_decay, {.lo = 0, .hi = 100});
  v.Field("warmup_steps", c.warmup_steps, {.lo = 0, .hi = 1e12});
  v.Field("grad_clip", c.grad_clip, {.lo = 1e-12, .hi = 1e12});
  v.Field("warm_train", c.warm_train, {.lo = 0, .hi = 1e12});
  v.Field("return_scale", c.return_scale, {.lo = 1e-12, .hi = 1e12});
  v.Field("max_timestep", c.max_timestep, {.lo = 0, .hi = 1e7});
}

// `apb meta-dt world-model|train` (one run per stage, same settings): the data, the budgets
// and both stages' settings, keys of [meta_dt] in data/presets/meta_dt/.
struct MetaDtRunConfig {
  std::string data;                 // directory of per-task datasets (absolute)
  std::string world_model_file;     // stage train: stage 1's world_model.h5 (absolute)
  int64_t world_model_updates = 0;  // 0: from world_model_epochs
  double world_model_epochs = 601;   // passes over all tasks' transitions (ignored if updates > 0)
  int64_t train_updates = 200000;
  double reduced_world_model_epochs = 0;  // --reduced: the stages' reduced budget (0: none)
  int64_t reduced_train_updates = 0;
  int64_t eval_every = 1000;        // updates per loss-curve point
  uint64_t seed = 0;
  int num_threads = 0;
  MetaDtWorldModelConfig world_model;
  MetaDtTransformerConfig transformer;
};

template <class V>
void VisitFields(MetaDtRunConfig& c, V& v) {
  v.Field("data", c.data, {});
  v.Field("world_model_file", c.world_model_file, {});
  v.Field("world_model_updates", c.world_model_updates, {.lo = 0, .hi = 1e12, .identity = false});
  v.Field("world_model_epochs", c.world_model_epochs, {.lo = 0, .hi = 1e9, .identity = false});
  v.Field("train_updates", c.train_updates, {.lo = 1, .hi = 1e12, .identity = false});
  v.Field("reduced_world_model_epochs", c.reduced_world_model_epochs,
          {.lo = 0, .hi = 1e9, .identity = false});
  v.Field("reduced_train_updates", c.reduced_train_updates,
          {.lo = 0, .hi = 1e12, .identity = false});
  v.Field("eval_every", c.eval_every, {.lo = 1, .hi = 1e12});
  v.Field("seed", c.seed, {.lo = 0, .hi = 9.0e15});
  v.Field("threads", c.num_threads, {.lo = 0, .hi = 4096, .identity = false});
  v.Section("world_model", c.world_model);
  v.Section("transformer", c.transformer);
}

// The segment settings of a run: the world model's h and z width, the transformer's K and k.
DtSegmentConfig SegmentConfig(const MetaDtWorldModelConfig& wm, const MetaDtTransformerConfig& dt,
                              int64_t max_timestep);
// The longest episode over the datasets.
int64_t LongestEpisode(const std::vector<const storage::Dataset*>& tasks);
// The transformer of stage 2's settings for states, actions and z of these widths.
nn::DecisionTransformerConfig MakeTransformerConfig(const MetaDtTransformerConfig& dt,
                                                    int64_t state_dim, int64_t act_dim,
                                                    int64_t context_dim, int64_t max_timestep);

// Stage 1.
class WorldModelLearner final : public LossLearner {
 public:
  // `data` must outlive the learner.
  WorldModelLearner(const MetaDtWorldModelConfig& config, const DtSegmentSampler& data,
                    uint64_t seed);
  double Update() override;
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  // DIR/world_model.h5: the model's tensors (storage/param_checkpoint.h, entry "world_model")
  // and the attribute context_horizon.
  void SaveModel(const std::string& path) const override;
  double LearningSeconds() const override { return seconds_; }

 private:
  MetaDtWorldModelConfig config_;
  const DtSegmentSampler& data_;
  nn::ParamSet params_;
  MetaDtWorldModel model_;
  std::unique_ptr<nn::Adam> adam_;
  Rng rng_;
  WorldModelCache cache_;
  WorldModelBatch batch_;
  double seconds_ = 0;
};

// Loads a world_model.h5 of stage 1 into `params` (built for `config`; another shape or
// context_horizon fails naming the file and what differs).
void LoadWorldModel(const std::string& path, const MetaDtWorldModelConfig& config,
                    nn::ParamSet& params);

// Stage 2. `data` has its contexts and prompt errors attached (AttachContexts) and must
// outlive the learner.
class MetaDtLearner final : public LossLearner {
 public:
  MetaDtLearner(const MetaDtTransformerConfig& config, const DtSegmentSampler& data,
                uint64_t seed);
  double Update() override;
  void Save(h5::File& f, const std::string& group) const override;
  void Load(const h5::File& f, const std::string& group) override;
  // DIR/policy.h5: the transformer's tensors (entry "decision_transformer"), the datasets
  // state_mean, state_std (state_dim) and return_scale (tasks x 2), attributes return_scale
  // (the divisor), horizon and prompt_length.
  void SaveModel(const std::string& path) const override;
  double LearningSeconds() const override { return seconds_; }

  nn::DecisionTransformer& model() { return model_; }
  nn::ParamSet& params() { return params_; }

 private:
  MetaDtTransformerConfig config_;
  const DtSegmentSampler& data_;
  nn::ParamSet params_;
  int group_;
  nn::DecisionTransformer model_;
  std::unique_ptr<nn::Adam> adam_;
  nn::DtTrainConfig train_;
  Rng rng_;
  nn::DtCache cache_;
  DtBatch segments_, prompts_;
  double seconds_ = 0;
};

// A stage-2 policy.h5 read back for the test stage: the transformer (built from `dt`'s
// settings, the file's horizon, prompt length and timestep table, z of context_dim and actions
// of act_dim; a different shape fails naming the file and tensor) and what it was trained with.
struct LoadedMetaDt {
  std::unique_ptr<nn::ParamSet> params;
  std::unique_ptr<nn::DecisionTransformer> model;
  std::vector<float> state_mean, state_std;  // (state_dim)
  std::vector<double> return_scale;          // (tasks x 2) every training task's [min, max]
  double divisor = 500;                      // returns-to-go were divided by it
  int64_t max_timestep = 0;
  double MaxReturn() const;                  // over the training tasks
};
LoadedMetaDt LoadMetaDtPolicy(const std::string& path, const MetaDtTransformerConfig& dt,
                              int64_t context_dim, int64_t act_dim);

}  // namespace apb::rl
