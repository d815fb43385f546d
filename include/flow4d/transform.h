#pragma once
// A log seen through the training augmentation: turned about z, mirrored (y -> -y) and/or read backwards
// in time, points, flow and poses alike, its ground truth, ground and evaluation masks still valid. For
// asking what a model takes its cues from. `flow4d transform` is this call. Part of flow4d::tools.
#include <cstddef>
#include <string>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API TransformOptions {
  double yaw_degrees = 0;  // turn every frame's points and flow about z
  bool mirror = false;     // then y -> -y: traffic drives on the other side of the road
  bool reverse = false;  // frames in reverse order, each flow exact from each body's rigid motion (needs instance ids)
  bool force = false;    // replace an existing `out`
};

// Writes the transformed copy of `input` at `out` and returns its frame count. Throws flow4d::Error when
// there is nothing to do, for a non-finite or out-of-range yaw, an unreadable log, or an `out` that exists
// without force or is the input.
FLOW4D_API size_t transform_log(const std::string& input, const std::string& out, const TransformOptions& options);

}  // namespace flow4d
