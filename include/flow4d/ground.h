#pragma once
// Ground segmentation for sweeps without a ground mask: line fits in polar bins (Himmelsbach et al., IV
// 2010; host_ref/ground_segmentation.h has the method). The parameters, with defaults for a roof-mounted
// sensor whose points are in the sensor's own frame (the ground about 1.73 m below the origin); for points
// in a vehicle frame whose origin is on the ground (Argoverse 2 sweeps, generated logs) set ground_z = 0.
// The defaults were chosen by measurement on an Argoverse 2 sample and generated logs (docs/own-data.md,
// "Ground").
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

// Throws flow4d::Error, naming the field, its value, the limit and what to change, unless every field is
// finite and in its range (segments 3 .. 4096; sizes > 0, tolerances >= 0, lengths at most 10 km; refine_cell
// 0 or > 0) and the grids stay small: at most 8192 range bins per segment, 4,194,304 bins in all (segments x
// bins) and 4,194,304 refinement cells (cells() squared, 2048 x 2048), about 80 MiB and 0.2 s at most.
// segment_ground and the Engine (EngineOptions::ground_params, at construction) run it.
FLOW4D_API void check_ground_params(const GroundParams& params);

// The ground mask of one sweep (N x 3 points), computed on the CPU: non-zero = ground. Throws flow4d::Error
// for parameters check_ground_params refuses.
FLOW4D_API std::vector<uint8_t> segment_ground(std::span<const float> points, const GroundParams& params = {});

}  // namespace flow4d
