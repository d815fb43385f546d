#pragma once
// The CPU definition of the VFE (docs/model.md §2): per-point features, the twin of vfe_features.comp, and
// the voxel features they lead to, the twin of vfe_voxel.comp.
#include "host_ref/sparse_conv.h"
#include "host_ref/voxelize.h"

namespace flow4d::ref {

// The 9 VFE features of each point from a voxelization: the point, its offset from its voxel's mean and
// its offset from its voxel's centre; zeros for dropped points.
RowMatrix vfe_features(const Voxelization& v, const VoxelSpec& spec);

// Per site, the mean over its points of ReLU(vfe_features W + bias): the VFE's output (W is 9 x C).
RowMatrix voxel_features(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias);

}  // namespace flow4d::ref
