#pragma once
// The CPU executor's VFE: ref::voxel_features (host_ref/point_features.h, the definition) computed the way
// the device computes it (shaders/vfe_voxel.comp, point_head.comp): per site, each point's 9 features, its
// Linear + ReLU and the running sum over the site's points in one pass, without the n x 9 and n x 16
// per-point matrices; the 16 point features of pc0 again for the head. Each output is the same sum in the
// same order as the definition's (features . W over the 9 inputs, then + bias, ReLU; points in `order`),
// so the two agree to rounding; VfeFastTest holds them within 1e-6.
#include <cstddef>

#include "host_ref/point_features.h"

namespace flow4d::cpu {

// The executor computes the definitions' results, in their vocabulary.
using namespace ref;

// Per site, the mean over its points of ReLU(vfe_features W + bias), W 9 x 16.
RowMatrix voxel_features_fast(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias);

// ReLU(vfe_features W + bias) of points first .. first + count - 1 (ReLU(bias) for dropped points).
RowMatrix point_features_fast(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias,
                              size_t first, size_t count);

}  // namespace flow4d::cpu
