// flow4d::train_model: the public call over the trainer (src/train/trainer.h).
#include "flow4d/train.h"

#include "api/runtime_environment.h"
#include "flow4d/error.h"
#include "flow4d/interrupt.h"
#include "train/shipped_weights.h"
#include "train/trainer.h"

namespace flow4d {

TrainResult train_model(const TrainOptions& options, const TrainProgressFn& progress) {
  api::
      runtime_options_from_environment();  // the CPU executor's kernels (FLOW4D_CPU_KERNELS), which training's convs share
  // After every step: a stop request ends the run there; its last checkpoint resumes it.
  const TrainProgressFn each_step = [&progress](const TrainStep& step, int64_t total) {
    throw_if_stop_requested();
    if (progress) progress(step, total);
  };
  const train::TrainSummary s = train::run_training(train::plan_run(options), each_step);
  return {s.first_step, s.steps, s.seconds, s.forward_s, s.backward_s, s.optimizer_s};
}

void export_checkpoint(const std::string& checkpoint, const std::string& out, bool half, bool force) {
  train::export_checkpoint(checkpoint, out, half, force);
}

std::string shipped_weights_path(uint32_t frames, const std::string& model) {
  return train::shipped_weights_path(frames, api::runtime_options_from_environment().weights_dir, model);
}

std::string shipped_weights_provenance(uint32_t frames, const std::string& model) {
  return train::shipped_weights(frames, model).trained_on;
}

SynthOptions shipped_scene(uint32_t seed, int frames) {
  SynthOptions o;  // tiny's scene, the shipped weights' sensor
  o.beams = train::shipped_weights().beams;
  o.azimuth_steps = train::shipped_weights().azimuth_steps;
  o.variety = true;
  o.seed = seed;
  o.frames = frames;
  return o;
}

}  // namespace flow4d
