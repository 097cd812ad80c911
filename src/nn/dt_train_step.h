// One training step of Meta-DT's decision transformer (meta_dt/trainer.py train_step and
// train_meta_dt.py's optimiser): forward with dropout, MSE on the valid steps' actions,
// backward, global gradient-norm clipping (0.25), and AdamW at a linearly warmed-up learning
// rate. The dropout masks of step s come from DropoutSeed(seed, s, 0), s = Adam's step count,
// so a resumed run recomputes them.
#pragma once

#include <cstdint>

#include "nn/adam.h"
#include "nn/decision_transformer.h"
#include "nn/params.h"

namespace apb::nn {

struct DtTrainConfig {
  float learning_rate = 5e-5f;   // cheetah-vel's DT learning rate (baselines.md §7.2)
  int64_t warmup_steps = 10000;  // linear warm-up to learning_rate; 0: none
  float grad_clip = 0.25f;       // global L2 norm over the model's group
  uint64_t seed = 0;             // dropout streams
  void Validate() const;         // apb::Error naming the field
};

struct DtStepStats {
  double loss = 0;
  double grad_norm = 0;  // before clipping
};

// One step on `group` of `params` (the model's group); weight decay is Adam's (AdamW: make it
// with AdamConfig::weight_decay 1e-4 as Meta-DT does). `target` (batch * steps x act_dim) is
// the actions to predict, usually seg.actions.
DtStepStats DtTrainStep(DecisionTransformer& model, ParamSet& params, int group,
                        const DtSegment& seg, const DtSegment* prompt, ConstMatrixView target,
                        const DtTrainConfig& config, Adam& adam, DtCache& cache);

}  // namespace apb::nn
