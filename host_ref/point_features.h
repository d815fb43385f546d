#pragma once
// The CPU definition of the VFE (docs/model.md §2): per-point features, the twin of vfe_features.comp, and
// the voxel features they lead to, the twin of vfe_voxel.comp.
#include "host_ref/sparse_conv.h"
#include "host_ref/voxelize.h"

namespace flow4d::ref {

// The 9 VFE features of each point from a voxelization: the point, its offset from its voxel's mean and
// its offset from its voxel's centre; zeros for dropped points.
RowMatrix vfe_features(const Voxelization& v, const VoxelSpec& spec);
// The same for point i alone, whose site is s (-1: dropped, zeros). The caller passes the site it already
// knows: the one-pass VFE (vfe_fast.h) walks each site's points, and reading point_site per point again cost
// that stage 20 ms of 85 on the AV2 sample.
void vfe_point_features(const Voxelization& v, const VoxelSpec& spec, size_t i, int32_t s, float f[9]);

// Per site, the mean over its points of ReLU(vfe_features W + bias): the VFE's output (W is 9 x C).
RowMatrix voxel_features(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias);

}  // namespace flow4d::ref
