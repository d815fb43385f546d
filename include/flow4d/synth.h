#pragma once
// Generated LiDAR logs with ground-truth flow (OpenSceneFlow layout): a scene of moving and parked
// objects seen by a spinning sensor, for tests, demos and training data. `flow4d synth` is this call.
// Part of flow4d::tools.
#include <cstddef>
#include <cstdint>
#include <string>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API SynthOptions {
  int frames = 5;  // at 10 Hz, 1 .. 1000
  uint32_t seed = 1;
  std::string scale = "tiny";  // tiny (tests) or av2 (about 100 k points a frame)
  int beams = 0;               // laser beams (0: the scale's)
  int azimuth_steps = 0;       // rays per beam and sweep (0: the scale's)
  int eval_every = 0;          // mark every k-th frame with a successor as evaluated (eval_mask); 0: none
  float eval_radius = 50.0f;   // eval_every: m from the sensor in x-y
  // A varied training scene drawn from the seed (ego and traffic speeds, classes, noise; docs/own-data.md),
  // and, with it only: more pedestrians, traffic on either side, reversing egos.
  bool variety = false;
  double pedestrians = 1.0;
  bool either_side = false;
  bool reversing_ego = false;
  bool force = false;  // replace an existing file
};

struct FLOW4D_API SynthSummary {
  size_t frames = 0, points = 0;
};

// Writes the log at `out`, whole or not at all. Throws flow4d::Error on options out of range or that need
// `variety`, and on an existing `out` without `force`.
FLOW4D_API SynthSummary synthesize_log(const std::string& out, const SynthOptions& options = {});

}  // namespace flow4d
