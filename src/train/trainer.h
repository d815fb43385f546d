#pragma once
// `flow4d train`: Flow4D or DeltaFlow trained on the CPU with the reference's gradients (train/), the DeFlow
// loss and Adam, on logs with ground-truth flow. Deterministic for a seed: step s reads the sample at
// position s of a seeded shuffle of every (log, target frame) pair (a new shuffle each epoch) with an
// augmentation drawn from a generator seeded by (seed, s), so a resumed run repeats the uninterrupted one.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "flow4d/train.h"
#include "train/deflow_loss.h"
#include "model/graph.h"
#include "train/sample.h"

namespace flow4d::train {

// A run: the public options (flow4d/train.h, the one list of them) and what the trainer derives from
// them once (plan_run): the log lists with directories expanded, the model's frames, the augmentation
// and the loss's weighting. The model (train/run_model.h), grid and voxel size are settled when the run starts.
struct TrainRun : flow4d::TrainOptions {
  model::ModelConfig config;  // frames and range of the model trained
  bool mirror = true;         // augment: mirror (and, with rotate, turn about z)
  bool rotate = true;
  train::DeflowWeighting weighting = train::DeflowWeighting::metres;
};

// Checks the options' names and ranges (naming the bad one) and derives the run from them.
TrainRun plan_run(const flow4d::TrainOptions& options);

// One line of the run's record, as the CSV holds it (the public TrainStep).
using StepRecord = flow4d::TrainStep;

struct TrainSummary {
  int64_t first_step = 0, steps = 0;  // where this process started, and the total done
  double seconds = 0;                 // this process
  double forward_s = 0, backward_s = 0, optimizer_s = 0;
  std::vector<StepRecord> records;  // this process's steps
};

using Progress = TrainProgressFn;  // called after every step with the run's total

// The AV2 metrics of `weights` on every scorable target frame of `logs`, through the inference path itself
// (folded into a graph, run by the CPU executor, composed with the pose flow) and eval's own scoring: what
// a run's validation reports. Throws when no frame has flow labels and categories.
eval::Report score_weights(const model::ModelConfig& config, const core::TensorMap& weights,
                           const std::vector<LogFrames>& logs);

TrainSummary run_training(const TrainRun& run, const Progress& progress = {});

// The weights of a run's checkpoint as `out` (what the run would write at that step): for a run stopped
// early, or a look at one still going. Refuses to replace `out` unless `force`, and never the checkpoint.
void export_checkpoint(const std::string& checkpoint, const std::string& out, bool half, bool force);

}  // namespace flow4d::train
