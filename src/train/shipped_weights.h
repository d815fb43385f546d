#pragma once
// The weights that ship with flow4d-vk (tools/weights/, installed to share/flow4d/weights/): trained by
// `flow4d train` on generated scenes (docs/training.md), what `flow4d demo` runs unless told otherwise.
#include <string>

#include "synth/lidar_scene.h"

namespace flow4d::train {

struct ShippedWeights {
  const char* file;         // in tools/weights/
  const char* trained_on;   // one line for the demo to print
  int beams, azimuth_steps; // the sensor of the training scenes, so the demo scene is drawn like them
};
const ShippedWeights& shipped_weights();

// The shipped file: in $FLOW4D_WEIGHTS_DIR when that is set (an error if it is not there), else in share/flow4d/weights of the prefix the running executable
// is installed in, else the source tree's tools/weights, else the configured install prefix's. Throws naming the places looked in and the way out (--weights, --untrained).
std::string shipped_weights_path();

// A held-out generated scene of the training distribution (--variety, the training sensor).
synth::SceneOptions shipped_scene(uint32_t seed, int frames);

}  // namespace flow4d::train
