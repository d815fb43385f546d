#pragma once
// The smallest whole-model case the device tests share: a 2-frame untrained Flow4D on the first two
// frames of a tiny generated log (a few thousand points).
#include "model/graph.h"
#include "model/weights.h"
#include "model/window_input.h"
#include "synth/lidar_scene.h"

namespace flow4d::test {

struct TinyModel {
  model::ModelGraph graph;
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

// A tiny generated 6-frame log and the 5-frame model's window for one target frame (history clamped at
// the log's start); `frames` owns the points the window's spans view.
struct TinyWindow {
  std::vector<io::FrameData> frames;
  std::vector<model::LogFrame> window;
};

inline TinyWindow tiny_five_frame_window(size_t target) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 6;
  TinyWindow w{synth::make_scene(o), {}};
  for (size_t i : model::window_indices(target, 5, w.frames.size()))
    w.window.push_back({w.frames[i].lidar, w.frames[i].ground_mask, w.frames[i].pose});
  return w;
}

}  // namespace flow4d::test
