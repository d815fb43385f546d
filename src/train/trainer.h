#pragma once
// `flow4d train`: Flow4D trained on the CPU with the reference's gradients (train/), the DeFlow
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

struct TrainOptions {
  std::vector<std::string> train_logs, val_logs;  // .h5 logs with ground-truth flow
  model::ModelConfig config;                      // frames and range of the model trained
  std::string block;                              // block type; empty: --init's, or STDB-P for random weights
  std::string init;                               // weights to start from (safetensors); empty: seeded random
  double voxel_size = 0;                          // voxel edge (m) over the same range; 0: --init's, or 0.2 m
  int64_t steps = 1000;                           // optimizer steps
  int64_t batch = 1;                              // samples per step (their gradients averaged)
  double lr = 1e-3, lr_min = 0;                   // Adam's rate; the cosine schedule's end
  bool cosine = false;
  int64_t warmup = 0;
  double clip = 10.0;                             // global gradient norm (0: none)
  bool augment = true;                            // random rotation about z and mirror
  bool augment_rotation = true;                   // with augment: false keeps the mirror alone (yaw 0)
  bool reverse_time = false;                      // half the samples read backwards in time (needs instance ids)
  train::DeflowWeighting loss = train::DeflowWeighting::metres;  // deflow, or deflow-relative
  uint32_t seed = 1;
  int64_t val_every = 0;                          // steps between validations (0: only at the end)
  int64_t checkpoint_every = 50;                  // steps between checkpoints
  // Steps between rewrites of the CSV and the PNG (0: with the checkpoints only), so that a run can be
  // watched between checkpoints; rows past the checkpoint are dropped when the run is resumed.
  int64_t log_every = 50;
  std::string out;                                // the trained weights (safetensors)
  std::string checkpoint;                         // default: out + ".ckpt"; resumed from when it exists
  std::string csv;                                // default: out + ".csv"
  bool force = false;                             // replace out (a checkpoint is always resumed, never replaced)
  bool half = false;                              // write out as float16 (the checkpoint stays float32)
};

// One line of the run's record, as the CSV holds it (the public TrainStep).
using StepRecord = flow4d::TrainStep;

struct TrainSummary {
  int64_t first_step = 0, steps = 0;  // where this process started, and the total done
  double seconds = 0;                 // this process
  double forward_s = 0, backward_s = 0, optimizer_s = 0;
  std::vector<StepRecord> records;    // this process's steps
};

using Progress = TrainProgressFn;  // called after every step with the run's total

// The AV2 metrics of `weights` on every scorable target frame of `logs`, through the inference path itself
// (folded into a graph, run by the CPU executor, composed with the pose flow) and eval's own scoring: what
// a run's validation reports. Throws when no frame has flow labels and categories.
eval::Report score_weights(const model::ModelConfig& config, const core::TensorMap& weights, const std::vector<LogFrames>& logs);

TrainSummary run_training(const TrainOptions& options, const Progress& progress = {});

// The weights of a run's checkpoint as `out` (what the run would write at that step): for a run stopped
// early, or a look at one still going. Refuses to replace `out` unless `force`, and never the checkpoint.
void export_checkpoint(const std::string& checkpoint, const std::string& out, bool half, bool force);

}  // namespace flow4d::train
