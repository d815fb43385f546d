#pragma once
// Training Flow4D or DeltaFlow on the CPU, without PyTorch or CUDA (docs/training.md): the DeFlow loss, Adam,
// a CSV and a PNG of the run, and a checkpoint that the same call resumes bit for bit. `flow4d train` is this
// call with its options from the command line. Part of flow4d::tools.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "flow4d/synth.h"
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API TrainOptions {
  // OpenSceneFlow .h5 logs with ground-truth flow, or directories standing for their .h5 files (name order).
  std::vector<std::string> train_logs, val_logs;
  std::string out;               // the trained weights (safetensors, the layout Model::load reads)
  uint32_t frames = 2;           // frames the model reads, 2 .. 5
  int64_t steps = 1000;          // optimizer steps
  int64_t batch = 1;             // samples per step, their gradients averaged
  double lr = 1e-3, lr_min = 0;  // Adam's rate; with cosine, the schedule's end
  bool cosine = false;
  int64_t warmup = 0;            // linear warm-up steps
  double clip = 10.0;            // the gradients' global norm is clipped to this (0: none)
  std::string augment = "full";  // full (rotation about z and mirror), mirror, none
  bool reverse_time = false;     // half the samples read backwards in time (logs with instance ids)
  std::string loss = "deflow";   // deflow, or deflow-relative (errors of movers over 1 m/s divided by speed)
  uint32_t seed = 1;             // initial weights, data order and augmentation
  std::string init;              // weights to start from; empty: seeded random ones
  std::string model;             // flow4d or deltaflow; empty: init's, or flow4d
  std::string block;             // Flow4D: STDB-P, STDB-B, STDB-D, Conv4D; empty: init's, or STDB-P
  // DeltaFlow: the widths (10, the first and last 16) and the residual blocks per stage (9; the ninth is never
  // read); empty: init's, or MinkUNet18's (16, 32, 64, 128, 256, 256, 128, 64, 32, 16 and 2 each)
  std::vector<uint32_t> planes, num_layer;
  double voxel_size = 0;          // metres; 0: init's, or 0.2
  int64_t val_every = 0;          // steps between validations on val_logs (0: at the end only)
  int64_t checkpoint_every = 50;  // steps between checkpoints (0: at the end only)
  int64_t log_every = 50;         // steps between rewrites of the CSV and the PNG (0: with the checkpoints)
  std::string checkpoint, csv;    // default: out + ".ckpt", out + ".csv"; an existing checkpoint is resumed
  bool force = false;             // replace an existing out (a checkpoint is resumed, never replaced)
  bool half = false;              // write out as float16
};

// One optimizer step, as the CSV records it.
struct FLOW4D_API TrainStep {
  int64_t step = 0;  // 0-based
  double loss = 0, lr = 0, grad_norm = 0, seconds = 0;
  int64_t points = 0;  // points the loss saw
  // The loss's three terms: the mean end-point error of the slow (< 0.4 m/s), mid and fast (> 1 m/s) points,
  // 0 where a group is empty, averaged over the step's samples. Whether movers are learned shows here first.
  std::array<double, 3> group_mean{};
};

struct FLOW4D_API TrainResult {
  int64_t first_step = 0, steps = 0;  // where this call started (a resumed run: its checkpoint's step), the total
  double seconds = 0, forward_seconds = 0, backward_seconds = 0, optimizer_seconds = 0;  // this call's
};

// Called after every step with the run's total number of steps.
using TrainProgressFn = std::function<void(const TrainStep&, int64_t total_steps)>;

// Trains and writes out, its CSV, PNG and checkpoint. Throws flow4d::Error for a bad option, a missing or
// unreadable log, an output that exists without force or is one of the logs, or a checkpoint of another run.
FLOW4D_API TrainResult train_model(const TrainOptions& options, const TrainProgressFn& progress = {});

// The weights of a run's checkpoint written as `out`, as the run would write them at that step.
FLOW4D_API void export_checkpoint(const std::string& checkpoint, const std::string& out, bool half = false,
                                  bool force = false);

// The weights that ship with flow4d, trained by this command on generated scenes (docs/training.md):
// Flow4D for 2 frames (what the demo runs) or 5 (the paper's count), DeltaFlow (`model` "deltaflow") for 2.
// The file (in FLOW4D_WEIGHTS_DIR when that is set, an error if it is not there; else where flow4d is
// installed, else the source tree's tools/weights), and one line on what they were trained on. Throws
// flow4d::Error for another model or frame count, or a missing file.
FLOW4D_API std::string shipped_weights_path(uint32_t frames = 2, const std::string& model = "flow4d");
FLOW4D_API std::string shipped_weights_provenance(uint32_t frames = 2, const std::string& model = "flow4d");
// A scene drawn like the shipped weights' training scenes (their sensor, a varied scene), for a seed:
// seeds from 1000000 were held out of their training.
FLOW4D_API SynthOptions shipped_scene(uint32_t seed, int frames);

}  // namespace flow4d
