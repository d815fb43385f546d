#pragma once
// The voxel grid of a model and the frames it voxelizes: what the checkpoint's config says, what the
// window input hands to an executor.
#include <array>
#include <cstdint>
#include <span>

#include "core/sparse.h"

namespace flow4d::core {

// A rigid transform as the top 3 rows of a 4x4 matrix, float32 (already rounded from the float64
// pose product, §1).
struct Transform {
  std::array<std::array<float, 4>, 3> m = {{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}}};
  static Transform identity() { return {}; }
};

// The voxel grid of one model: point cloud range, cubic voxel size, frames along t.
struct VoxelSpec {
  std::array<float, 3> min = {-51.2f, -51.2f, -3.2f};
  std::array<float, 3> max = {51.2f, 51.2f, 3.2f};
  float voxel = 0.2f;
  uint32_t frames = 1;
  // X, Y, Z = round((max - min) / voxel), T = frames. Throws on a degenerate spec.
  Grid grid() const;
  bool operator==(const VoxelSpec&) const = default;
};

// One frame's points, as an executor voxelizes them.
struct FramePoints {
  std::span<const float> xyz;  // 3 floats per point
  Transform to_reference;      // warp into the reference (pc1) ego frame
  uint32_t t = 0;              // time index of this frame
};

}  // namespace flow4d::core
