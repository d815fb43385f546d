#include "core/voxel_spec.h"

#include <cmath>

#include "flow4d/error.h"

namespace flow4d::core {

Grid VoxelSpec::grid() const {
  if (!(voxel > 0) || !std::isfinite(voxel)) throw Error("voxel size must be a positive number");
  if (frames == 0) throw Error("the voxel grid needs at least one frame");
  uint32_t dims[3];
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(min[a]) || !std::isfinite(max[a]) || !(max[a] > min[a]))
      throw Error("point cloud range must have min < max on every axis");
    const double n = std::round((double(max[a]) - double(min[a])) / double(voxel));
    if (n < 1 || n > 65536) throw Error("point cloud range / voxel size gives an unusable grid");
    dims[a] = uint32_t(n);
  }
  Grid g{dims[0], dims[1], dims[2], frames};
  check_grid(g);
  return g;
}

}  // namespace flow4d::core
