// flow4d::train_model: the public options in the trainer's vocabulary (src/train/trainer.h).
#include "flow4d/train.h"

#include "api/runtime_environment.h"
#include "flow4d/error.h"
#include "formats/h5log.h"
#include "train/trainer.h"

namespace flow4d {

namespace {

train::TrainOptions trainer_options(const TrainOptions& p) {
  if (p.frames < 2 || p.frames > 5) throw Error("train: frames must be 2 .. 5, not " + std::to_string(p.frames));
  if (p.augment != "full" && p.augment != "mirror" && p.augment != "none")
    throw Error("train: augment must be full, mirror or none, not '" + p.augment + "'");
  if (p.loss != "deflow" && p.loss != "deflow-relative")
    throw Error("train: loss must be deflow or deflow-relative, not '" + p.loss + "'");
  train::TrainOptions o;
  o.train_logs = io::expand_log_paths(p.train_logs, "train: training log");
  o.val_logs = io::expand_log_paths(p.val_logs, "train: validation log");
  o.config.voxels.frames = p.frames;
  o.block = p.block;
  o.init = p.init;
  o.voxel_size = p.voxel_size;
  o.steps = p.steps;
  o.batch = p.batch;
  o.lr = p.lr;
  o.lr_min = p.lr_min;
  o.cosine = p.cosine;
  o.warmup = p.warmup;
  o.clip = p.clip;
  o.augment = p.augment != "none";
  o.augment_rotation = p.augment == "full";
  o.reverse_time = p.reverse_time;
  o.loss = p.loss == "deflow-relative" ? train::DeflowWeighting::relative : train::DeflowWeighting::metres;
  o.seed = p.seed;
  o.val_every = p.val_every;
  o.checkpoint_every = p.checkpoint_every;
  o.log_every = p.log_every;
  o.out = p.out;
  o.checkpoint = p.checkpoint;
  o.csv = p.csv;
  o.force = p.force;
  o.half = p.half;
  return o;
}

}  // namespace

TrainResult train_model(const TrainOptions& options, const TrainProgressFn& progress) {
  api::runtime_options_from_environment();  // the CPU executor's kernels (FLOW4D_CPU_KERNELS), which training's convs share
  const train::TrainSummary s = train::run_training(trainer_options(options), progress);
  return {s.first_step, s.steps, s.seconds, s.forward_s, s.backward_s, s.optimizer_s};
}

void export_checkpoint(const std::string& checkpoint, const std::string& out, bool half, bool force) {
  train::export_checkpoint(checkpoint, out, half, force);
}

}  // namespace flow4d
