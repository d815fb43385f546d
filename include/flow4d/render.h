#pragma once
// Pictures of flow: a bird's-eye PNG of one frame (ground truth | prediction | error where both exist;
// docs/metrics.md says what a panel shows) and optionally a coloured PLY point cloud. `flow4d render` is
// this call. Part of flow4d::tools.
#include <cstddef>
#include <string>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API RenderOptions {
  std::string
      prediction;       // a flow file of flow4d infer (or a log with in-log results: result); empty: ground truth only
  std::string result;   // the prediction is a log: its flow is dataset `result` in each frame
  std::string frame;    // timestamp or index of the frame (empty: the first)
  std::string ply;      // also write a coloured PLY point cloud here
  float range = 40.0f;  // metres shown around the ego vehicle, each way
  int pixels = 640;     // panel width and height
  float max_flow = 1.0f;  // m per frame at full colour
  bool force = false;     // replace an existing PNG or PLY
};

struct FLOW4D_API RenderSummary {
  std::string timestamp;
  size_t points = 0;
  int width = 0, height = 0;
  bool compared = false;  // ground truth, prediction and error side by side
};

// Throws flow4d::Error for a frame that is not in the log or has no successor, no flow to show, a
// prediction that does not match the frame, or an output that exists without force or is an input.
FLOW4D_API RenderSummary render_frame(const std::string& log, const std::string& png,
                                      const RenderOptions& options = {});

}  // namespace flow4d
