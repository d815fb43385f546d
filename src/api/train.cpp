// flow4d::train_model: the public options in the trainer's vocabulary (src/train/trainer.h).
#include "flow4d/train.h"

#include <algorithm>
#include <filesystem>

#include "flow4d/error.h"
#include "train/trainer.h"

namespace flow4d {

namespace {

// A directory stands for its .h5 logs, in name order.
std::vector<std::string> expand_logs(const std::vector<std::string>& args, const std::string& what) {
  std::vector<std::string> logs;
  for (const std::string& a : args) {
    if (!std::filesystem::is_directory(a)) {
      if (!std::filesystem::exists(a)) throw Error("train: " + what + " log '" + a + "' does not exist");
      logs.push_back(a);
      continue;
    }
    std::vector<std::string> found;
    for (const auto& e : std::filesystem::directory_iterator(a))
      if (e.is_regular_file() && e.path().extension() == ".h5") found.push_back(e.path().string());
    if (found.empty()) throw Error("train: " + what + " directory '" + a + "' holds no .h5 log");
    std::sort(found.begin(), found.end());
    logs.insert(logs.end(), found.begin(), found.end());
  }
  return logs;
}

train::TrainOptions trainer_options(const TrainOptions& p) {
  if (p.frames < 2 || p.frames > 5) throw Error("train: frames must be 2 .. 5, not " + std::to_string(p.frames));
  if (p.augment != "full" && p.augment != "mirror" && p.augment != "none")
    throw Error("train: augment must be full, mirror or none, not '" + p.augment + "'");
  if (p.loss != "deflow" && p.loss != "deflow-relative")
    throw Error("train: loss must be deflow or deflow-relative, not '" + p.loss + "'");
  train::TrainOptions o;
  o.train_logs = expand_logs(p.train_logs, "training");
  o.val_logs = expand_logs(p.val_logs, "validation");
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
  o.loss = p.loss == "deflow-relative" ? ref::train::DeflowWeighting::relative : ref::train::DeflowWeighting::metres;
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
  const train::TrainSummary s = train::run_training(trainer_options(options), progress);
  return {s.first_step, s.steps, s.seconds, s.forward_s, s.backward_s, s.optimizer_s};
}

void export_checkpoint(const std::string& checkpoint, const std::string& out, bool half, bool force) {
  train::export_checkpoint(checkpoint, out, half, force);
}

}  // namespace flow4d
