// Meta-DT's training data drawn from per-task datasets (baselines.md §7.1; the reference's
// meta_dt/dataset.py and context/dataset.py), one storage::Dataset per training task:
//  - the world model's context of a transition t: the h transitions before t in its episode
//    (states, actions, rewards), zero-padded in front when t is less than h steps in;
//  - K-step segments for the decision transformer: a start s uniform over every step of every
//    episode of every task, steps [s, min(s + K, episode end)) placed at the END of the K rows,
//    the rows before them padding (mask 0): a segment is shorter than K when it starts less
//    than K steps before its episode's end, exactly as the reference left-pads them. States
//    are normalised with the mean and std over all tasks' observations (+1e-6), returns-to-go
//    are the undiscounted sums to the episode end divided by the return scale, and timesteps
//    are the step within the episode, capped at max_timestep - 1. A segment never crosses an
//    episode boundary. Padded rows hold zeros.
//  - the k-step prompt of a task, the reference's training-time choice: one of the task's 3
//    highest-return episodes at random, and a start in [h, length - k] drawn with probability
//    proportional to the world model's summed prediction error over the k steps (uniform
//    before errors are given). The reference reads these episodes from separate prompt
//    files, which apb's datasets do not have: the top-3 episodes of the task's own dataset
//    stand in for them. Episodes shorter than h + k give a prompt from start 0, left-padded.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "common/rng.h"
#include "nn/decision_transformer.h"
#include "nn/tensor.h"
#include "storage/dataset.h"

namespace apb::rl {

struct DtSegmentConfig {
  int64_t horizon = 20;         // K
  int64_t prompt_length = 5;    // k
  int64_t context_horizon = 4;  // h, the world model's window
  int64_t max_timestep = 200;   // timesteps are capped at max_timestep - 1
  double return_scale = 500.0;  // returns-to-go are divided by it
  int64_t context_dim = 16;     // width of the z rows (SetContexts)
};

// Owning storage of a batch of `batch` sequences of `steps` rows each (row b * steps + t),
// with its nn::DtSegment view.
struct DtBatch {
  int64_t batch = 0, steps = 0;
  nn::RowMatrix returns_to_go, states, contexts, actions;  // (batch*steps x 1 | ds | dz | da)
  std::vector<int32_t> timesteps;                          // (batch*steps)
  std::vector<uint8_t> mask;                               // (batch*steps)
  std::vector<int> task;                                   // (batch) the task of each sequence
  void Resize(int64_t batch, int64_t steps, int64_t state_dim, int64_t context_dim,
              int64_t act_dim);
  nn::DtSegment View() const;
};

// The h-transition context windows of rows (any rows of one task), time-major as nn::Gru
// reads them: row j * rows.size() + i is step j of the window of rows[i].
struct ContextWindows {
  nn::RowMatrix states, actions, rewards;  // (h*B x ds), (h*B x da), (h*B x 1)
};

class DtSegmentSampler {
 public:
  // The datasets must outlive the sampler and agree in obs/act width (apb::Error naming the
  // task otherwise, and for a dataset without transitions).
  DtSegmentSampler(std::vector<const storage::Dataset*> tasks, const DtSegmentConfig& config);

  int num_tasks() const { return static_cast<int>(tasks_.size()); }
  int64_t state_dim() const { return state_dim_; }
  int64_t act_dim() const { return act_dim_; }
  const DtSegmentConfig& config() const { return config_; }
  const storage::Dataset& dataset(int task) const { return *tasks_[task].data; }
  // Episode e of task k is rows [EpisodeBegin(k, e), EpisodeEnd(k, e)).
  int64_t num_episodes(int task) const;
  int64_t EpisodeBegin(int task, int64_t e) const { return tasks_[task].bounds[e]; }
  int64_t EpisodeEnd(int task, int64_t e) const { return tasks_[task].bounds[e + 1]; }
  // The episode holding `row`.
  int64_t EpisodeOf(int task, int64_t row) const;
  // [min, max] undiscounted episode return of a task's dataset (the reference's return_scale).
  double ReturnMin(int task) const { return tasks_[task].return_min; }
  double ReturnMax(int task) const { return tasks_[task].return_max; }
  // Replaces the states' normalisation (the test stage's own episodes use stage 2's).
  void SetStateNormalization(std::span<const float> mean, std::span<const float> std);
  std::span<const float> state_mean() const { return mean_; }
  std::span<const float> state_std() const { return std_; }

  // The windows of `rows` of `task` into *out (resized).
  void Windows(int task, std::span<const int64_t> rows, ContextWindows* out) const;
  // The window of `row` of `task` as window i of the n that *out (sized h*n rows) holds.
  void FillWindow(int task, int64_t row, int64_t i, int64_t n, ContextWindows* out) const;

  // z of every transition of `task` (N x context_dim), copied into segments' contexts.
  void SetContexts(int task, nn::RowMatrix z);
  // Whether every task has its contexts.
  bool HasContexts() const;
  // The world model's prediction error of every transition of `task` (N): prompt weights.
  void SetPromptErrors(int task, std::span<const float> errors);

  // `batch` segments of K rows into *out, uniformly over all tasks' segments.
  void SampleSegments(int64_t batch, Rng& rng, DtBatch* out) const;
  // The segment of `task` starting at `row` into sequence b of *out (sized for K steps).
  void FillSegment(int task, int64_t row, int64_t b, DtBatch* out) const;
  // One prompt of k rows per sequence of `segments`, each of that sequence's task, into *out.
  void SamplePrompts(const DtBatch& segments, Rng& rng, DtBatch* out) const;
  // The prompt of `task` from episode e starting at `row` into sequence b of *out.
  void FillPrompt(int task, int64_t e, int64_t row, int64_t b, DtBatch* out) const;

 private:
  struct Task {
    const storage::Dataset* data = nullptr;
    std::vector<int64_t> bounds;       // (E + 1) episode row ranges
    std::vector<double> rtg;           // (N) return to go within the episode
    double return_min = 0, return_max = 0;
    std::vector<int64_t> top;          // (<= 3) episodes of highest return
    nn::RowMatrix z;                   // (N x context_dim) or empty
    std::vector<std::vector<double>> prompt_cdf;  // (top) cumulative start weights, or empty
  };
  // Copies steps [row, row + len) of task into rows [r0, r0 + len) of *out.
  void CopySteps(const Task& t, int64_t row, int64_t len, int64_t r0, DtBatch* out) const;

  DtSegmentConfig config_;
  std::vector<Task> tasks_;
  std::vector<int64_t> segment_offsets_;  // (tasks + 1) cumulative transition counts
  int64_t state_dim_ = 0, act_dim_ = 0;
  std::vector<float> mean_, std_;         // (state_dim)
};

}  // namespace apb::rl
