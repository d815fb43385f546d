// flow4d::segment_ground: the CPU definition, for callers who want the mask itself; and its parameters' check.
#include "flow4d/ground.h"

#include "host_ref/ground_segmentation.h"

namespace flow4d {

void check_ground_params(const GroundParams& params) { ref::check_params(params); }

std::vector<uint8_t> segment_ground(std::span<const float> points, const GroundParams& params) {
  return ref::segment_ground(points, params);
}

}  // namespace flow4d
