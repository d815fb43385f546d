#pragma once
// Warping and dynamic voxelization on the device (shaders/warp_voxel_keys, segment_mean), with the sort
// and run extraction, or the occupancy bitmap (shaders/voxel_*), that put sites in canonical order. CPU
// twins: host_ref/voxelize.h (the definition, a sort) and cpu/voxelize.h (a bitmap).
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "host_ref/voxelize.h"
#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// The name of the dispatches that warp a frame and key its points, which profiles count as the warp stage.
inline constexpr const char* kWarpDispatch = "warp + voxel keys";

// Where a recorded voxelization's inputs are written (ops::rewrite_inputs): host-visible places that the
// recording copies from, or the input buffers themselves where they are mapped.
struct VoxelizeInputs {
  std::vector<float*> frames;      // 3 floats per point, `capacity` points each (nullptr for 0)
  std::vector<uint32_t> capacity;  // each frame's points, padding included
  std::vector<uint32_t> t;         // each frame's time index (pushed, so fixed by the recording)
  float* poses = nullptr;          // 12 floats per frame: its to_reference rows
  uint32_t* counts = nullptr;      // per frame: its real points (the rest of `capacity` is padding)
};

// Device buffers of a voxelization; the layout of ref::Voxelization. Site buffers are sized for the
// worst case (one site per point); n_sites says how many are filled.
struct DeviceVoxelization {
  core::Grid grid;
  uint32_t n_points = 0, n_sites = 0;
  uint32_t capacity = 0;                     // pair slots (the sort's: a power of two)
  std::unique_ptr<vk::Buffer> points;        // 3 floats per point, frames concatenated (as given)
  std::unique_ptr<vk::Buffer> warped;        // 3 floats per point
  std::unique_ptr<vk::Buffer> pairs;         // uvec2 (key, point) in site order: .y is `order`
  std::shared_ptr<vk::Buffer> site_keys;     // n_sites keys, ascending
  std::unique_ptr<vk::Buffer> site_start;    // n_sites + 1
  std::unique_ptr<vk::Buffer> point_site;    // int per point, -1 when dropped
  std::unique_ptr<vk::Buffer> site_mean;     // 3 floats per site
  std::unique_ptr<vk::Buffer> count;         // the number of sites, on the device
  std::unique_ptr<vk::Buffer> poses;         // each frame's to_reference, 3 rows of 4 floats
  std::unique_ptr<vk::Buffer> frame_counts;  // each frame's real points (uint)
  VoxelizeInputs inputs;
};

// How sites get their canonical order. sort: a radix sort of the (key, point) pairs and a pass over its
// runs. bitmap: the occupied cells marked in an occupancy bitmap of the grid and ranked (as the CPU
// executor's cpu::voxelize_fast does), each point placed in its site's run by counting, the runs put in
// point order; it skips the sort's passes, and pays where the bitmap's words are not many more than the
// points. automatic: bitmap where that holds (voxelize_fast's rule) and the bitmap binds whole, else sort.
// Every path gives the same buffers, bit for bit. bitmap_reversed is for tests: the bitmap path with each
// site's points placed in the reverse of the order they ran in, so every run has to be sorted.
enum class VoxelizePath { automatic, sort, bitmap, bitmap_reversed };

// `quotient_error_ulps` is for tests: the shader's float quotient (d / voxel) made this many ulps wrong,
// up for even points and down for odd ones, as a device's division may be (Vulkan allows 2.5 ulp); the
// cells must come out the same.
// Uploads the frames, warps, voxelizes and runs the sequence (the site count is read back).
DeviceVoxelization voxelize(vk::Sequence& seq, std::span<const core::FramePoints> frames, const core::VoxelSpec& spec,
                            uint32_t quotient_error_ulps = 0, VoxelizePath path = VoxelizePath::automatic);
// The same recorded but not run: the site count is on the device only (`count`; n_sites stays 0), so a
// caller can record more work sized by the worst case (one site per point) before its next host wait.
// `padded`: each frame's points padded to this many (at least its own) with points that join no site, so
// that the recording fits any sample whose frames have at most as many points (rewrite_inputs).
DeviceVoxelization record_voxelize(vk::Sequence& seq, std::span<const core::FramePoints> frames,
                                   const core::VoxelSpec& spec, uint32_t quotient_error_ulps = 0,
                                   VoxelizePath path = VoxelizePath::automatic, std::span<const uint32_t> padded = {});
// Writes another sample's frames into a voxelization recorded with record_voxelize and kept (Sequence::run
// with keep): each frame at most as many points as the recording's padded count and the same time index.
// The Sequence's replay() then voxelizes them. Throws where the frames do not fit.
void rewrite_inputs(const DeviceVoxelization& v, std::span<const core::FramePoints> frames);
// The most points (all frames together, padding included) a window may have on this device: the sort's
// pairs and the points' coordinates are bound whole.
uint64_t voxelize_point_limit(const vk::Context& ctx);
// The path `automatic` takes for `n` points in `grid` on this device.
bool voxelize_takes_bitmap(const vk::Context& ctx, uint32_t n, const core::Grid& grid);

// Makes a voxelization recorded with record_voxelize usable as `size` sites (at most n_points) before its
// count is known: keys past the count become NO_KEY and site starts past it repeat (empty runs), and n_sites
// becomes `size`. Work sized by it treats the rows past the count as empty sites; a count above `size` is
// found in `count` after the sequence runs (the rows past `size` are then missing, nothing overflows).
void size_voxelization(vk::Sequence& seq, DeviceVoxelization& v, uint32_t size);

// Reads everything back into the CPU reference's layout (for checks and tests).
ref::Voxelization to_host(const DeviceVoxelization& v);

// means[s] = mean of rows[p] over the points p of site s (`channels` floats per row, one row per point).
// Records into `seq`.
void segment_mean(vk::Sequence& seq, const DeviceVoxelization& v, vk::Buffer& rows, uint32_t channels,
                  vk::Buffer& means);

}  // namespace flow4d::ops
