#pragma once
// The weights that ship with flow4d-vk (tools/weights/, installed to share/flow4d/weights/): trained by
// `flow4d train` on generated scenes (docs/training.md), what `flow4d demo` runs unless told otherwise.
#include <cstdint>
#include <string>

#include "synth/lidar_scene.h"

namespace flow4d::train {

struct ShippedWeights {
  const char* file;          // in tools/weights/
  const char* trained_on;    // one line for the demo to print
  int beams, azimuth_steps;  // the sensor of the training scenes, so the demo scene is drawn like them
};
// The shipped weights of `model` ("flow4d" or "deltaflow") of `frames` frames: Flow4D for 2 (what the demo
// runs by default) or 5 (the paper's frame count, trained from the 2-frame weights), DeltaFlow for 2; any
// other choice is an error naming these.
const ShippedWeights& shipped_weights(uint32_t frames = 2, const std::string& model = "flow4d");

// The shipped file for `frames`: in `weights_dir` when given (FLOW4D_WEIGHTS_DIR, read at the API edge; an
// error if it is not there), else in share/flow4d/weights of the prefix the running executable is installed
// in, else the source tree's tools/weights, else the configured install prefix's. Throws naming the places
// looked in and the way out (--weights, --untrained).
std::string shipped_weights_path(uint32_t frames = 2, const std::string& weights_dir = "",
                                 const std::string& model = "flow4d");

}  // namespace flow4d::train
