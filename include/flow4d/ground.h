#pragma once
// Ground segmentation for sweeps without a ground mask: line fits in polar bins (Himmelsbach et al., IV
// 2010; host_ref/ground_segmentation.h has the method). The parameters, with defaults for a roof-mounted
// sensor whose points are in the sensor's own frame (the ground about 1.73 m below the origin); for points
// in a vehicle frame whose origin is on the ground (Argoverse 2 sweeps, generated logs) set ground_z = 0.
// The defaults were chosen by measurement on an Argoverse 2 sample and generated logs (docs/ground.md).
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API GroundParams {
  uint32_t segments = 360;        // angular segments (1 degree each)
  float bin_size = 0.5f;          // m, range bins along each segment
  float max_range = 120.0f;       // m, points farther out are never ground
  float ground_z = -1.73f;        // expected ground height at the origin: -(sensor height) in a roof sensor's frame
  float max_start_offset = 0.8f;  // m, how far a segment's first ground line may start from ground_z
  float max_slope = 0.1f;         // |dz/dr| of a ground line
  float max_fit_error = 0.1f;     // m, RMS distance of a line's prototypes from it
  float max_step = 0.3f;          // m, height jump allowed where one ground line follows another
  float max_gap = 3.0f;           // m, bins farther than this from every ground line get no ground
  float threshold = 0.2f;         // m, a point is ground up to this far above its bin's ground line
  // Refinement in square cells (0 turns it off): a cell's ground height is the median, over its 3 x 3
  // neighbourhood, of each cell's lowest point that the line fits call ground; a point in a cell with a
  // height is ground when it lies within refine_band of it, above or below.
  float refine_cell = 2.0f;                                                                                  // m
  float refine_band = 0.3f;                                                                                  // m
  uint32_t cells() const { return refine_cell > 0 ? uint32_t(std::ceil(2 * max_range / refine_cell)) : 0; }  // per side
  uint32_t bins() const { return uint32_t(std::ceil(max_range / bin_size)); }
};

// The ground mask of one sweep (N x 3 points), computed on the CPU: non-zero = ground.
FLOW4D_API std::vector<uint8_t> segment_ground(std::span<const float> points, const GroundParams& params = {});

}  // namespace flow4d
