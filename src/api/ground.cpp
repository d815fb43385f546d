// flow4d::segment_ground: the CPU definition, for callers who want the mask itself.
#include "flow4d/ground.h"

#include "host_ref/ground_segmentation.h"

namespace flow4d {

std::vector<uint8_t> segment_ground(std::span<const float> points, const GroundParams& params) {
  return ref::segment_ground(points, params);
}

}  // namespace flow4d
