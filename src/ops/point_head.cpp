#include "ops/point_head.h"

#include <vector>

#include "flow4d/error.h"
#include "ops/grid_spec.h"
#include "ops/rows.h"
#include "ops/vfe.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
constexpr uint32_t kWeightCount = 1315;                         // WEIGHTS in shaders/point_head.comp
constexpr uint32_t kPackedFloats = (kWeightCount + 3) / 4 * 4;  // whole vec4s (WEIGHT_VEC4S)
}  // namespace

std::unique_ptr<vk::Buffer> pack_head_weights(vk::Context& ctx, const core::RowMatrix& vfe_w,
                                              std::span<const float> vfe_b, const ref::HeadWeights& head) {
  if (vfe_w.rows() != 9 || vfe_w.cols() != 16 || vfe_b.size() != 16 || head.w1.rows() != 32 || head.w1.cols() != 32 ||
      head.b1.size() != 32 || head.w2.rows() != 32 || head.w2.cols() != 3 || head.b2.size() != 3)
    throw Error("point head: the fused head takes a 9 -> 16 VFE and 32 -> 32 -> 3 head");
  std::vector<float> packed;
  packed.reserve(kPackedFloats);
  auto add = [&](const float* data, size_t count) { packed.insert(packed.end(), data, data + count); };
  add(vfe_w.data(), 144);  // row-major [in][out], as the shader indexes them
  add(vfe_b.data(), 16);
  add(head.w1.data(), 1024);
  add(head.b1.data(), 32);
  add(head.w2.data(), 96);
  add(head.b2.data(), 3);
  packed.resize(kPackedFloats, 0.0f);  // the shader reads a uniform block of vec4s
  auto b = std::make_unique<vk::Buffer>(ctx, uint64_t(packed.size()) * 4);
  b->upload(packed);
  return b;
}

bool fused_head_fits(const vk::Context& ctx, uint32_t n_sites) {
  return uint64_t(n_sites) * 16 * 4 <= ctx.limits().max_storage_buffer_range;
}

void point_head(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec, vk::Buffer& weights,
                vk::Buffer& voxel_features, uint32_t first, uint32_t n, const HeadOutputs& out) {
  vk::Context& ctx = seq.context();
  const bool keep = out.point_features != nullptr;
  if (keep != (out.hidden != nullptr)) throw Error("point_head: point features and hidden rows go together");
  if (uint64_t(first) + n > v.n_points) throw Error("point_head: points beyond the voxelization");
  if (weights.size() < kPackedFloats * 4ull) throw Error("point_head: weights not packed by pack_head_weights");
  if (out.residual.size() < uint64_t(n) * 12 || out.site.size() < uint64_t(n) * 4 ||
      (keep && (out.point_features->size() < uint64_t(n) * 64 || out.hidden->size() < uint64_t(n) * 128)))
    throw Error("point_head: an output is smaller than n rows");
  if (!fused_head_fits(ctx, v.n_sites)) throw Error("point_head: the voxel features do not fit one binding");
  if (voxel_features.size() < uint64_t(v.n_sites) * 64) throw Error("point_head: fewer voxel feature rows than sites");
  if (n == 0) return;
  struct Push {
    float min_voxel[4];
    uint32_t first, n, n_sites;
  };
  vk::Kernel& k = ctx.kernel(shaders::point_head, with_grid({keep ? 1u : 0u}, v.grid));
  vk::Buffer& unused = seq.scratch(4);  // bound in place of the rows KEEP = 0 does not write
  const std::vector<vk::ElementRange> ranges =
      keep ? vk::row_ranges(ctx, n, {12, 4, 64, 128}) : vk::row_ranges(ctx, n, {12, 4});
  for (const vk::ElementRange& r : ranges) {
    const vk::BufferRange features = keep ? vk::rows_of(*out.point_features, r, 64) : vk::BufferRange(unused);
    const vk::BufferRange hidden = keep ? vk::rows_of(*out.hidden, r, 128) : vk::BufferRange(unused);
    const Push push{
        {spec.min[0], spec.min[1], spec.min[2], spec.voxel}, uint32_t(first + r.first), uint32_t(r.count), v.n_sites};
    seq.dispatch_items(k,
                       {*v.warped, *v.point_site, *v.site_keys, *v.site_mean, voxel_features, weights,
                        vk::rows_of(out.residual, r, 12), vk::rows_of(out.site, r, 4), features, hidden},
                       push, r.count, "point head");
  }
}

void point_head_rows(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec,
                     const HeadWeightBuffers& w, vk::Buffer& voxel_features, uint32_t first, uint32_t n,
                     const HeadOutputs& out) {
  if ((out.point_features != nullptr) != (out.hidden != nullptr))
    throw Error("point_head: point features and hidden rows go together");
  if (uint64_t(first) + n > v.n_points) throw Error("point_head: points beyond the voxelization");
  if (out.residual.size() < uint64_t(n) * 12 || out.site.size() < uint64_t(n) * 4)
    throw Error("point_head: an output is smaller than n rows");
  if (n == 0) return;
  vk::Buffer& features = out.point_features ? *out.point_features : seq.scratch(uint64_t(n) * 16 * 4);
  vk::Buffer& hidden = out.hidden ? *out.hidden : seq.scratch(uint64_t(n) * 32 * 4);
  vk::Buffer& voxel_of_point = seq.scratch(uint64_t(n) * 16 * 4);
  vk::Buffer& head_in = seq.scratch(uint64_t(n) * 32 * 4);
  seq.copy(*v.point_site, out.site, uint64_t(n) * 4, uint64_t(first) * 4);
  point_features(seq, v, spec, w.vfe_w, w.vfe_b, 16, first, n, features);
  gather_rows(seq, voxel_features, 16, out.site, n, voxel_of_point);
  concat_rows(seq, voxel_of_point, 16, features, 16, n, head_in);
  linear_rows(seq, head_in, n, 32, w.w1, 32, {&w.b1, core::Activation::ReLU}, hidden);
  linear_rows(seq, hidden, n, 32, w.w2, 3, {&w.b2, core::Activation::None}, out.residual);
}

}  // namespace flow4d::ops
