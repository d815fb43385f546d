#pragma once
// The host side of shaders/common/grid_constants.glsl: a shader's own specialization constants (ids 0-3)
// followed by a site grid as ids 4-7, for every shader that decodes keys by constants (VFE and point head,
// the submanifold maps, pooling).
#include <cstdint>
#include <vector>

#include "flow4d/error.h"
#include "core/sparse.h"

namespace flow4d::ops {

inline std::vector<uint32_t> with_grid(std::vector<uint32_t> spec, const core::Grid& grid) {
  if (spec.size() > 4) throw Error("with_grid: ids 4-7 hold the grid");
  spec.resize(4, 0);
  spec.insert(spec.end(), {grid.x, grid.y, grid.z, grid.t});
  return spec;
}

}  // namespace flow4d::ops
