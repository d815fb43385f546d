#pragma once
// A LiDAR sweep as the engine takes it: points, the ego pose, an optional ground mask, a timestamp.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

// Row-major 4x4 identity, the pose of a frame whose points are already in the reference frame.
inline constexpr std::array<float, 16> kIdentityPose = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

// A frame borrowed from the caller: the engine reads these arrays and never writes to them.
struct FLOW4D_API FrameView {
  std::span<const float> points;               // N x 3 float32, row-major (x, y, z per point)
  std::array<float, 16> pose = kIdentityPose;  // ego vehicle -> world (city_SE3_egovehicle), row-major 4x4
  std::span<const uint8_t> ground;             // N entries, non-zero = ground point; empty when there is no mask
  std::string timestamp;                       // free-form (OpenSceneFlow logs use nanoseconds); copied into results
  size_t size() const { return points.size() / 3; }
};

// A frame that owns its arrays, as a FrameSource yields it.
struct FLOW4D_API Frame {
  std::string timestamp;
  std::vector<float> points;  // N x 3
  std::array<float, 16> pose = kIdentityPose;
  std::vector<uint8_t> ground;  // N, or empty
  size_t size() const { return points.size() / 3; }
  FrameView view() const { return {points, pose, ground, timestamp}; }
};

}  // namespace flow4d
