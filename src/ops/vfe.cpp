#include "ops/vfe.h"

#include <numeric>

#include "flow4d/error.h"
#include "ops/grid_spec.h"
#include "ops/rows.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
struct VfePush {
  float min_voxel[4];
  uint32_t first, n;
};
VfePush vfe_push(const core::VoxelSpec& spec, uint64_t first, uint64_t n) {
  return {{spec.min[0], spec.min[1], spec.min[2], spec.voxel}, uint32_t(first), uint32_t(n)};
}
}  // namespace

void voxel_features(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec, vk::Buffer& w,
                    vk::Buffer& bias, uint32_t cout, vk::Buffer& out, uint32_t channels) {
  if (out.size() < uint64_t(v.n_sites) * cout * 4) throw Error("voxel_features: output smaller than sites x channels");
  if (w.size() < 9ull * cout * 4 || bias.size() < cout * 4ull)
    throw Error("voxel_features: weights smaller than 9 x cout");
  if (channels == 0) channels = std::gcd(cout, kVfeChannelsPerInvocation);
  if (cout == 0 || cout % channels != 0) throw Error("voxel_features: channels per invocation must divide cout");
  if (cout % 4 != 0) throw Error("voxel_features: cout must be a multiple of 4 (the weights are read as vec4s)");
  vk::Context& ctx = seq.context();
  vk::Kernel& k = ctx.kernel(shaders::vfe_voxel, with_grid({cout, channels}, v.grid));
  const uint32_t groups = cout / channels;
  // Everything indexed by point is read whole (12 bytes a point); only the site rows are bound in ranges.
  for (const vk::ElementRange& r : vk::row_ranges(ctx, v.n_sites, {cout * 4u}))
    seq.dispatch_items(
        k, {*v.warped, *v.pairs, *v.site_start, *v.site_keys, *v.site_mean, w, bias, vk::rows_of(out, r, cout * 4u)},
        vfe_push(spec, r.first, r.count), r.count * groups, "vfe");
}

void point_features(vk::Sequence& seq, const DeviceVoxelization& v, const core::VoxelSpec& spec, vk::Buffer& w,
                    vk::Buffer& bias, uint32_t cout, uint32_t first, uint32_t n, vk::Buffer& out) {
  if (uint64_t(first) + n > v.n_points) throw Error("point_features: points beyond the voxelization");
  if (out.size() < uint64_t(n) * cout * 4) throw Error("point_features: output smaller than n x cout");
  if (n == 0) return;
  vk::Context& ctx = seq.context();
  vk::Buffer& features = seq.scratch(uint64_t(n) * 9 * 4);
  vk::Kernel& k = ctx.kernel(shaders::vfe_features, with_grid({}, v.grid));
  for (const vk::ElementRange& r : vk::row_ranges(ctx, n, {9 * 4}))
    seq.dispatch_items(k, {*v.warped, *v.point_site, *v.site_keys, *v.site_mean, vk::rows_of(features, r, 9 * 4)},
                       vfe_push(spec, first + r.first, r.count), r.count, "vfe");
  linear_rows(seq, features, n, 9, w, cout, {&bias, core::Activation::ReLU}, out);
}

}  // namespace flow4d::ops
