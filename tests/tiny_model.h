#pragma once
// The smallest whole-model case the device tests share: a 2-frame untrained Flow4D on the first two
// frames of a tiny generated log (a few thousand points).
#include "model/graph.h"
#include "model/weights.h"
#include "model/window_input.h"
#include "synth/lidar_scene.h"

namespace flow4d::test {

struct TinyModel {
  model::Flow4DGraph graph;
  model::ModelInput input;
};

inline TinyModel tiny_two_frame_model() {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 3;
  const auto frames = synth::make_scene(o);
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  TinyModel t{model::untrained_graph(cfg, 6), {}};
  const std::vector<model::LogFrame> window = {{frames[0].lidar, frames[0].ground_mask, frames[0].pose},
                                               {frames[1].lidar, frames[1].ground_mask, frames[1].pose}};
  t.input = model::prepare_input(window, cfg);
  return t;
}

}  // namespace flow4d::test
