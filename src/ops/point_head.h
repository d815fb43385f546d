#pragma once
// The point head on the device in one pass (shaders/point_head.comp; docs/model.md §5). CPU twin:
// ref::point_head (host_ref/point_head.h) after ref::vfe_features and the VFE's Linear + ReLU.
#include <cstdint>
#include <memory>

#include "host_ref/point_head.h"
#include "ops/voxelize.h"

namespace flow4d::ops {

// The VFE's linear layer (9 -> 16) and the head's two (32 -> 32, 32 -> 3) with their biases, packed in the
// order the shader reads them.
std::unique_ptr<vk::Buffer> pack_head_weights(vk::Context& ctx, const core::RowMatrix& vfe_w,
                                              std::span<const float> vfe_b, const ref::HeadWeights& head);

struct HeadOutputs {
  vk::Buffer& residual;                  // n x 3
  vk::Buffer& site;                      // n ints: each point's level-0 site, -1 where dropped
  vk::Buffer* point_features = nullptr;  // n x 16, written when given (with hidden)
  vk::Buffer* hidden = nullptr;          // n x 32
};

// Whether the fused head can read `voxel_features` (sites x 16 floats) through one binding; where it
// cannot, the head runs as its separate row ops, which read it in windows.
bool fused_head_fits(const vk::Context& ctx, uint32_t n_sites);

// The head for points first .. first + n - 1 of the voxelization, in one dispatch.
void point_head(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec, vk::Buffer& weights,
                vk::Buffer& voxel_features, uint32_t first, uint32_t n, const HeadOutputs& out);

// The same as separate row ops (vfe_features, linear, gather, concat, linear, linear), which read
// `voxel_features` in windows of one binding each: for site counts the fused head cannot bind.
struct HeadWeightBuffers {
  vk::Buffer &vfe_w, &vfe_b, &w1, &b1, &w2, &b2;  // as ref::HeadWeights and the VFE's 9 x 16
};
void point_head_rows(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec,
                     const HeadWeightBuffers& w, vk::Buffer& voxel_features, uint32_t first, uint32_t n,
                     const HeadOutputs& out);

}  // namespace flow4d::ops
