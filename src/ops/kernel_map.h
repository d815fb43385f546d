#pragma once
// Kernel maps (rulebooks) on the device as dense out -> in tables (shaders/kmap_*.comp). CPU twin:
// host_ref/kernel_map.h. Most callers want sparse::SiteSet, which builds each map once and caches it.
#include <cstdint>
#include <memory>
#include <vector>

#include "host_ref/conv_tiles.h"
#include "host_ref/kernel_map.h"
#include "ops/hash_table.h"
#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// Which rows of a site set are real when it is held at a guessed size (model/vulkan_network.h): the
// first counts[index], a count on the device; the rest are padding that no conv visits. No counts: all.
struct LiveRows {
  std::shared_ptr<vk::Buffer> counts;
  uint32_t index = 0;
  explicit operator bool() const { return counts != nullptr; }
};

// A tiled conv's walk over one offset group (host_ref/conv_tiles.h): `pairs` holds n_out (mask, row)
// uvec2s sorted by mask, so entry i names the i-th output row to visit; rows past the map's live count
// come last.
struct RowOrder {
  ref::OffsetGroup group;
  std::unique_ptr<vk::Buffer> pairs;
};

struct DeviceKernelMap {
  uint32_t n_out = 0, K = 0;
  std::unique_ptr<vk::Buffer> table;  // n_out * K ints, -1 where no neighbour
  std::vector<RowOrder> orders;       // one per offset group (ops/conv_order.h); empty: natural order
  LiveRows live;                      // of the output rows (set before order_rows)
};

// An empty map of n_out rows and K offsets (the table is filled by the op that builds it).
DeviceKernelMap make_map(vk::Context& ctx, uint32_t n_out, uint32_t K);

// Records the submanifold map of `n` sites (keys in canonical order, indexed by `hash`).
DeviceKernelMap submanifold_map(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                const HashTable& hash, const core::KernelShape& kernel);

struct DeviceDownsample {
  core::KernelShape stride;
  core::Grid out_grid;
  uint32_t n_in = 0, n_out = 0;
  std::shared_ptr<vk::Buffer> out_keys;  // n_out keys, canonical order
  std::unique_ptr<vk::Buffer> parent;    // n_in ints: output site of each input, -1 beyond the grid
  std::unique_ptr<vk::Buffer> offset;    // n_in ints: offset index r of each input
  DeviceKernelMap map;                   // out -> in, K = stride volume
};

// How a pooling finds its distinct output sites in canonical (ascending key) order
// (src/ops/pooling_map.cpp): an occupancy bitmap of the coarse grid, ranked by a scan (no sort), or a hash
// set of the parents whose keys alone are sorted. `automatic` takes the bitmap when the coarse grid's
// bitmap is small beside the site count and fits one binding. Both give ref::downsample's result.
enum class PoolingPath { automatic, bitmap, hashed };

// Pooling with kernel = stride. Runs `seq` once to learn the output site count, then records the map.
DeviceDownsample downsample(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                            const core::KernelShape& stride, PoolingPath path = PoolingPath::automatic);

// Pools by strides[0], the result by strides[1], and so on, in one submission: one host wait for all
// their site counts, where calling downsample() level by level waits once per level. Covers the leading
// strides whose levels take the bitmap path (at their site counts' upper bounds); the returned vector is
// shorter than `strides` (empty: nothing was run) where a level would not, and the caller pools the rest
// one at a time. With `device_count` (4 bytes on the device, written by work `seq` holds, such as
// ops::record_voxelize's count), `n` is only an upper bound and the chain's level 0 gets its count from
// there: the front's n_in is then the first the host learns of it.
std::vector<DeviceDownsample> downsample_chain(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                               const std::vector<core::KernelShape>& strides,
                                               vk::Buffer* device_count = nullptr);

// Every level's site count of the chain downsample_chain_sized would record, without its maps: runs
// `seq`. Empty (nothing recorded) when some level would not take the bitmap path.
std::vector<uint32_t> pooled_site_counts(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                         const std::vector<core::KernelShape>& strides, vk::Buffer& device_count);

// downsample_chain with every level's size guessed instead of read back, so nothing runs and the maps and
// everything after them go into the same submission. sizes[0] is the input's (at most n: `device_count`
// holds its real count), sizes[l + 1] level l's output; each is clamped to what its buffers hold, and the
// chain's n_in / n_out are the clamped sizes. The rows past a level's real count are inert: keys NO_KEY,
// parents -1, so maps built at the sizes give the real sites exactly the maps of their real counts. After
// the sequence runs, `counts` holds the real counts: one above its size means a level did not fit, and
// everything recorded from the chain is not valid (nothing reads or writes past a buffer either way).
// Empty when some level would not take the bitmap path.
struct SizedChain {
  std::vector<DeviceDownsample> levels;
  std::vector<uint32_t> sizes;         // the clamped sizes, one per level
  std::shared_ptr<vk::Buffer> counts;  // sizes.size() uint32 on the device
};
SizedChain downsample_chain_sized(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                  const std::vector<core::KernelShape>& strides, vk::Buffer& device_count,
                                  std::vector<uint32_t> sizes);

// Records the inverse conv's map: rows = the pooling's input sites, in their order.
DeviceKernelMap inverse_map(vk::Sequence& seq, const DeviceDownsample& down);

}  // namespace flow4d::ops
