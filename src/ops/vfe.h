#pragma once
// The voxel feature encoder on the device (shaders/vfe_features, vfe_voxel; docs/model.md §2). CPU twins:
// ref::vfe_features and ref::voxel_features (host_ref/point_features.h).
#include <cstdint>

#include "ops/voxelize.h"

namespace flow4d::ops {

// Site features (n_sites x cout): the mean over each site's points of ReLU(features(point) W + bias),
// fused, so no per-point rows are stored. W is 9 x cout. Each invocation computes `channels` of a site's
// channels (a divisor of cout; 0: kVfeChannelsPerInvocation or fewer), computing each point's features once
// for them; the result does not depend on it.
void voxel_features(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec, vk::Buffer& w,
                    vk::Buffer& bias, uint32_t cout, vk::Buffer& out, uint32_t channels = 0);

// The default group: the AV2-scale bench (BM_VoxelFeaturesVulkan/C, five 104 k-point sweeps) on lavapipe,
// 1 / 2 / 4 / 8 / 16 channels: 146 / 95 / 76 / 60 / 56 ms with the weights in uniform blocks (8 and 16 again:
// 56 / 54); with them in storage buffers 177 / 135 / 114 / 102 / 227 ms (one channel was the shader before).
// 8 keeps two invocations a site, for devices whose neighbouring invocations diverge at a site's end.
inline constexpr uint32_t kVfeChannelsPerInvocation = 8;

// Per-point features of points first .. first + n - 1 (n x cout rows), for the point head:
// ReLU(features(point) W + bias), zeros through the linear layer for dropped points.
void point_features(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec, vk::Buffer& w,
                    vk::Buffer& bias, uint32_t cout, uint32_t first, uint32_t n, vk::Buffer& out);

}  // namespace flow4d::ops
