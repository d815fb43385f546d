#pragma once
// What one training step reads: a window of frames of a log with ground-truth flow, turned into the
// model's input and the target its loss compares against, after the data augmentation Flow4D's authors
// use (a random rotation about z and a random mirror, applied to the whole scene consistently).
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "core/sparse.h"
#include "formats/h5log.h"
#include "model/graph.h"
#include "model/window_input.h"

namespace flow4d::train {

// A log's frames in memory, ground truth included. Logs of generated scenes are small (a few MB a frame).
struct LogFrames {
  std::string name;
  std::vector<io::FrameData> frames;
};
// Reads every frame; a log without flow labels, or with a frame without a ground mask, is refused (it
// cannot train or validate).
LogFrames load_log(const std::string& path);

// A rotation about z by `yaw` (radians), then, when `mirror`, y -> -y; with `reverse`, the window is
// read backwards in time (train/time_reversal.h).
struct Augmentation {
  double yaw = 0;
  bool mirror = false;
  bool reverse = false;
  static Augmentation none() { return {}; }
  // Uniform yaw in [-pi, pi) (0 without `rotate`) and a fair coin for the mirror.
  static Augmentation draw(std::mt19937_64& rng, bool rotate = true);
};

// The frames of a window seen through the augmentation: every frame's points (in its own ego frame) and
// its flow go through the same map A, and each pose P becomes F P A^-1 (F: the mirror, or the identity),
// so the ego motion between frames is the conjugate A T A^-1 of the real one and every pose stays rigid.
io::FrameData augment_frame(const io::FrameData& f, const Augmentation& a);

struct TrainSample {
  model::ModelInput input;
  core::RowMatrix gt_residual;  // per pc0 model point (input.pc0_kept order): ground-truth flow - pose flow
  std::vector<uint8_t> valid;   // per pc0 model point: flow_is_valid and a finite target
};

// The sample whose pc0 is frame `target` of the log (target + 1 < frames), augmented; reversed, the same
// pair of frames the other way: pc0 is frame target + 1 and pc1 frame target.
TrainSample make_sample(const LogFrames& log, size_t target, const model::ModelConfig& config, const Augmentation& a);

// Frames of a log that can be a target: every frame with a successor.
inline size_t targets_of(const LogFrames& log) { return log.frames.size() > 1 ? log.frames.size() - 1 : 0; }

}  // namespace flow4d::train
