#include "ops/voxelize.h"

#include <algorithm>
#include <bit>
#include <cstring>

#include "flow4d/error.h"
#include "ops/occupancy_bitmap.h"
#include "ops/scan.h"
#include "ops/sort.h"
#include "ops/tail_fill.h"
#include "ops/unique_runs.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

uint64_t voxelize_point_limit(const vk::Context& ctx) {
  const uint64_t limit = ctx.limits().max_storage_buffer_range;
  return std::min<uint64_t>(std::bit_floor(limit / 8), limit / 12);
}

bool voxelize_takes_bitmap(const vk::Context& ctx, uint32_t n, const core::Grid& grid) {
  return bitmap_fits(ctx, grid) && bitmap_pays(n, grid);
}

namespace {

// Each frame's points (the warp reads none past its count, so the padding's bytes do not matter), its
// pose (three rows) and its point count.
void write_inputs(const VoxelizeInputs& in, std::span<const core::FramePoints> frames) {
  for (size_t i = 0; i < frames.size(); ++i) {
    const size_t n = frames[i].xyz.size();
    if (n) std::memcpy(in.frames[i], frames[i].xyz.data(), n * 4);
    std::memcpy(in.poses + 12 * i, frames[i].to_reference.m.data(), 48);
    in.counts[i] = uint32_t(n / 3);
  }
}

bool use_bitmap(const vk::Context& ctx, VoxelizePath path, uint32_t n, const core::Grid& grid) {
  if (path == VoxelizePath::sort) return false;
  if (path == VoxelizePath::automatic) return voxelize_takes_bitmap(ctx, n, grid);
  if (!bitmap_fits(ctx, grid))
    throw Error("voxelize: the grid's occupancy bitmap (" + std::to_string(bitmap_words(grid) * 4) +
                " bytes) exceeds the device's binding limit");
  return true;
}

// The sort path's site order: the pairs sorted by key (stably, so each site's points stay in point order)
// and their runs.
void record_sorted_sites(vk::Sequence& seq, DeviceVoxelization& v) {
  sort_pairs(seq, *v.pairs, v.n_points, 0, grid_key_bits(v.grid.volume()));
  unique_runs(seq, *v.pairs, v.n_points, {v.site_keys.get(), v.site_start.get(), v.point_site.get(), *v.count});
}

// The bitmap path's: the occupied cells' rows and keys, each point's site and each site's size, the sizes
// scanned into run starts and the pairs placed into their runs (each run is put in point order by the
// means' pass, record_site_means).
void record_bitmap_sites(vk::Sequence& seq, DeviceVoxelization& v, vk::Buffer& keyed, const DeviceBitmap& bitmap,
                         bool reversed) {
  vk::Context& ctx = seq.context();
  const uint32_t n = v.n_points;
  const std::string name = "voxelize (bitmap)";
  record_bitmap_rows(seq, bitmap, vk::BufferRange(*v.count, 0, 4), *v.site_keys, name);
  vk::Buffer& sizes = seq.scratch(uint64_t(std::max(n, 1u)) * 4);
  seq.fill(sizes, 0);
  struct Push {
    uint32_t n;
  };
  seq.dispatch_items(ctx.kernel(shaders::voxel_point_sites),
                     {keyed, *bitmap.bits, *bitmap.first_row, *v.point_site, sizes}, Push{n}, n, name);
  exclusive_scan(seq, sizes, *v.site_start, n, vk::BufferRange(*v.site_start, uint64_t(n) * 4, 4));
  seq.dispatch_items(ctx.kernel(shaders::voxel_scatter, {reversed ? 1u : 0u}),
                     {keyed, *v.point_site, *v.site_start, sizes, *v.pairs}, Push{n}, n, name);
}

// segment_mean, first putting each site's run in point order where `order_runs` (the bitmap path's runs).
void record_site_means(vk::Sequence& seq, const DeviceVoxelization& v, vk::Buffer& rows, uint32_t channels,
                       vk::Buffer& means, bool order_runs) {
  if (rows.size() < uint64_t(v.n_points) * channels * 4) throw Error("segment_mean: fewer rows than points");
  if (means.size() < uint64_t(v.n_sites ? v.n_sites : 0) * channels * 4) throw Error("segment_mean: output too small");
  if (channels == 0 || channels > 64) throw Error("segment_mean: 1 to 64 channels");
  // Sized by the point count: the site count may not be known on the host yet (it is read on the device).
  seq.dispatch_items(seq.context().kernel(shaders::segment_mean, {channels, order_runs ? 1u : 0u}),
                     {*v.pairs, *v.site_start, rows, means, *v.count}, v.n_points, "segment mean");
}

}  // namespace

DeviceVoxelization record_voxelize(vk::Sequence& seq, std::span<const core::FramePoints> frames,
                                   const core::VoxelSpec& spec, uint32_t quotient_error_ulps, VoxelizePath path,
                                   std::span<const uint32_t> padded) {
  vk::Context& ctx = seq.context();
  DeviceVoxelization v;
  v.grid = spec.grid();
  if (!padded.empty() && padded.size() != frames.size()) throw Error("voxelize: one padded count per frame");
  uint64_t total = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto& f = frames[i];
    if (f.xyz.size() % 3) throw Error("a frame's points are not a multiple of 3 floats");
    if (f.t >= v.grid.t) throw Error("frame time index " + std::to_string(f.t) + " is outside the grid's T");
    const uint64_t count = f.xyz.size() / 3;
    if (!padded.empty() && padded[i] < count) throw Error("voxelize: a frame padded to fewer points than it has");
    v.inputs.capacity.push_back(padded.empty() ? uint32_t(std::min<uint64_t>(count, UINT32_MAX)) : padded[i]);
    v.inputs.t.push_back(f.t);
    total += v.inputs.capacity.back();
  }
  if (total >= (1u << 31)) throw Error("voxelize: more than 2^31 points");
  const uint32_t n = v.n_points = uint32_t(total);
  const bool bitmap = use_bitmap(ctx, path, n, v.grid);
  v.capacity = bitmap ? n : sort_capacity(n);
  // The sort and the per-point coordinates are bound whole (8 bytes a pair slot, 12 a point); everything
  // wider is bound in ranges. Say so up front rather than fail on some binding half-way.
  const uint64_t limit = ctx.limits().max_storage_buffer_range;
  if (uint64_t(v.capacity) * 8 > limit || uint64_t(n) * 12 > limit) {
    const uint64_t most = voxelize_point_limit(ctx);
    throw Error("a window of " + std::to_string(n) + " points is more than this device can voxelize (" +
                std::to_string(most) + " at most with " + std::to_string(limit) +
                " bytes per binding): lower --max-points or the frame count, or use --backend cpu");
  }

  v.points = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 12);
  v.warped = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 12);
  v.pairs = std::make_unique<vk::Buffer>(ctx, uint64_t(std::max(v.capacity, 1u)) * 8);
  v.site_keys = std::make_shared<vk::Buffer>(ctx, uint64_t(n) * 4);
  v.site_start = std::make_unique<vk::Buffer>(ctx, uint64_t(n + 1) * 4);
  v.point_site = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 4);
  v.site_mean = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 12);
  v.count = std::make_unique<vk::Buffer>(ctx, 4);
  v.poses = std::make_unique<vk::Buffer>(ctx, std::max<uint64_t>(frames.size(), 1) * 48);
  v.frame_counts = std::make_unique<vk::Buffer>(ctx, std::max<uint64_t>(frames.size(), 1) * 4);
  // In the sample's submission (no wait per frame), at places a replay of it writes anew.
  uint64_t at = 0;
  for (uint32_t capacity : v.inputs.capacity) {
    v.inputs.frames.push_back(static_cast<float*>(seq.input(*v.points, uint64_t(capacity) * 12, at)));
    at += uint64_t(capacity) * 12;
  }
  v.inputs.poses = static_cast<float*>(seq.input(*v.poses, frames.size() * 48));
  v.inputs.counts = static_cast<uint32_t*>(seq.input(*v.frame_counts, frames.size() * 4));
  write_inputs(v.inputs, frames);

  // The warp's (key, point) pairs: sorted in place, or read by the bitmap path's passes into v.pairs.
  vk::Buffer& keyed = bitmap ? seq.scratch(uint64_t(std::max(n, 1u)) * 8) : *v.pairs;
  DeviceBitmap cells;
  if (bitmap)
    cells = record_bitmap(seq, v.grid);
  else
    seq.fill(*v.pairs, 0xFFFFFFFFu);  // padding sorts last
  struct WarpKeysPush {
    float min_voxel[4];
    uint32_t grid[4];
    uint32_t base, n, t, pose;
  };
  if (quotient_error_ulps > 3) throw Error("voxelize: a quotient error of more than 3 ulps is not a device's");
  vk::Kernel& warp_keys = ctx.kernel(shaders::warp_voxel_keys, {quotient_error_ulps, bitmap ? 1u : 0u});
  uint32_t base = 0;
  for (uint32_t i = 0; i < frames.size(); ++i) {
    const uint32_t count = v.inputs.capacity[i];
    WarpKeysPush push{};
    std::memcpy(push.min_voxel, spec.min.data(), sizeof(float) * 3);
    push.min_voxel[3] = spec.voxel;
    push.grid[0] = v.grid.x, push.grid[1] = v.grid.y, push.grid[2] = v.grid.z, push.grid[3] = v.grid.t;
    push.base = base;
    push.n = count;
    push.t = v.inputs.t[i];
    push.pose = i;
    seq.dispatch_items(warp_keys,
                       {*v.points, *v.warped, keyed, bitmap ? *cells.bits : keyed, *v.poses, *v.frame_counts}, push,
                       count, kWarpDispatch);
    base += count;
  }
  if (bitmap)
    record_bitmap_sites(seq, v, keyed, cells, path == VoxelizePath::bitmap_reversed);
  else
    record_sorted_sites(seq, v);
  record_site_means(seq, v, *v.warped, 3, *v.site_mean, bitmap);
  return v;
}

void rewrite_inputs(const DeviceVoxelization& v, std::span<const core::FramePoints> frames) {
  const VoxelizeInputs& in = v.inputs;
  if (frames.size() != in.capacity.size())
    throw Error("voxelize: a replay with " + std::to_string(frames.size()) + " frames of a recording of " +
                std::to_string(in.capacity.size()));
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].xyz.size() % 3) throw Error("a frame's points are not a multiple of 3 floats");
    if (frames[i].xyz.size() / 3 > in.capacity[i])
      throw Error("voxelize: a frame has more points than its recording holds");
    if (frames[i].t != in.t[i]) throw Error("voxelize: a replay's frame time indices differ from its recording's");
  }
  write_inputs(in, frames);
}

void size_voxelization(vk::Sequence& seq, DeviceVoxelization& v, uint32_t size) {
  if (size > v.n_points) throw Error("size_voxelization: more sites than points");
  fill_tail(seq, *v.count, 0, *v.site_keys, size, 0xFFFFFFFFu);
  repeat_tail(seq, *v.count, 0, *v.site_start, size + 1);
  v.n_sites = size;
}

DeviceVoxelization voxelize(vk::Sequence& seq, std::span<const core::FramePoints> frames, const core::VoxelSpec& spec,
                            uint32_t quotient_error_ulps, VoxelizePath path) {
  DeviceVoxelization v = record_voxelize(seq, frames, spec, quotient_error_ulps, path);
  seq.run();
  v.count->download(&v.n_sites, 4);
  return v;
}

ref::Voxelization to_host(const DeviceVoxelization& v) {
  ref::Voxelization h;
  h.sites.grid = v.grid;
  h.sites.keys = v.site_keys->download_as<uint32_t>(v.n_sites);
  h.warped = v.warped->download_as<float>(size_t(v.n_points) * 3);
  h.point_site = v.point_site->download_as<int32_t>(v.n_points);
  h.site_start = v.site_start->download_as<uint32_t>(size_t(v.n_sites) + 1);
  const auto pairs = v.pairs->download_as<uint32_t>(size_t(h.site_start.back()) * 2);
  for (uint32_t j = 0; j < h.site_start.back(); ++j) h.order.push_back(pairs[2 * j + 1]);
  h.site_mean = v.site_mean->download_as<float>(size_t(v.n_sites) * 3);
  return h;
}

void segment_mean(vk::Sequence& seq, const DeviceVoxelization& v, vk::Buffer& rows, uint32_t channels,
                  vk::Buffer& means) {
  record_site_means(seq, v, rows, channels, means, false);
}

}  // namespace flow4d::ops
