#include "nn/dt_train_step.h"

#include <string>

#include "nn/grad_clip.h"
#include "nn/lr_schedule.h"

namespace apb::nn {

void DtTrainConfig::Validate() const {
  if (!(learning_rate > 0.0f)) {
    throw Error("nn: DtTrainConfig learning_rate must be positive, got " +
                std::to_string(learning_rate));
  }
  if (warmup_steps < 0) {
    throw Error("nn: DtTrainConfig warmup_steps must be >= 0, got " +
                std::to_string(warmup_steps));
  }
  if (!(grad_clip > 0.0f)) {
    throw Error("nn: DtTrainConfig grad_clip must be positive, got " + std::to_string(grad_clip));
  }
}

DtStepStats DtTrainStep(DecisionTransformer& model, ParamSet& params, int group,
                        const DtSegment& seg, const DtSegment* prompt, ConstMatrixView target,
                        const DtTrainConfig& config, Adam& adam, DtCache& cache) {
  config.Validate();
  const int64_t step = adam.step(group);
  DtStepStats stats;
  params.ZeroGrad(group);
  model.Forward(seg, prompt, true, DropoutSeed(config.seed, static_cast<uint64_t>(step), 0),
                cache);
  stats.loss = model.ActionLoss(seg, target, cache);
  model.Backward(seg, prompt, cache);
  const int groups[1] = {group};
  stats.grad_norm = ClipGradNorm(config.grad_clip, groups, params);
  adam.SetLearningRate(group, LinearWarmupLr(config.learning_rate, step, config.warmup_steps));
  adam.Step(params);
  return stats;
}

}  // namespace apb::nn
