#pragma once
// The CPU definition of the VFE's per-point features (docs/model.md §2), the twin of vfe_features.comp.
#include "host_ref/voxelize.h"

namespace flow4d::ref {

// The 9 VFE features of each point from a voxelization: the point, its offset from its voxel's mean and
// its offset from its voxel's centre; zeros for dropped points.
RowMatrix vfe_features(const Voxelization& v, const VoxelSpec& spec);

}  // namespace flow4d::ref
