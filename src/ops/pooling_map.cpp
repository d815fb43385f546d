// ops::downsample: a pooling's output sites and maps without sorting its input sites. The output order is
// ascending key (ref::downsample), so what has to be ordered is the distinct parents only: either ranked
// straight off an occupancy bitmap of the coarse grid, or, where that bitmap would be large, collected in a
// hash set and sorted.
#include <algorithm>
#include <bit>

#include "flow4d/error.h"
#include "ops/kernel_map.h"
#include "ops/scan.h"
#include "ops/sort.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {

struct ParentPush {
  uint32_t grid[4], out_grid[4];
  int32_t stride[4];
  uint32_t n;
};

ParentPush parent_push(const ref::Grid& grid, const DeviceDownsample& d) {
  const ref::Grid& o = d.out_grid;
  const ref::KernelShape& s = d.stride;
  return {{grid.x, grid.y, grid.z, grid.t}, {o.x, o.y, o.z, o.t}, {s.k[0], s.k[1], s.k[2], s.k[3]}, d.n_in};
}

std::string op_name(const DeviceDownsample& d) { return "kernel map down " + d.stride.str(); }

constexpr uint32_t kBitmapGroupWords = 4;  // GROUP_WORDS in shaders/common/pool_bitmap.glsl

// The bitmap's words, padded to whole groups.
uint64_t bitmap_words(const ref::Grid& out_grid) {
  const uint64_t cells_per_group = 32ull * kBitmapGroupWords;
  return (out_grid.volume() + cells_per_group - 1) / cells_per_group * kBitmapGroupWords;
}

// Bitmap: when the scan over its words costs no more than a few passes over the sites, and it binds whole.
bool use_bitmap(const vk::Context& ctx, uint32_t n, const ref::Grid& out_grid) {
  const uint64_t words = bitmap_words(out_grid);
  return words <= 4ull * n + 4096 && words * 4 <= ctx.limits().max_storage_buffer_range;
}

// Marks the parents (kmap_down_mark.comp), counts and scans them per group of words (kmap_down_bits.comp),
// runs, and ranks them (kmap_down_bitmap_keys.comp, kmap_down_rank.comp): d.parent then holds rows.
void bitmap_parents(vk::Sequence& seq, vk::Buffer& keys, const ref::Grid& grid, DeviceDownsample& d) {
  vk::Context& ctx = seq.context();
  const uint32_t words = uint32_t(bitmap_words(d.out_grid)), groups = words / kBitmapGroupWords;
  auto bitmap = std::make_unique<vk::Buffer>(ctx, uint64_t(words) * 4);
  auto first_row = std::make_unique<vk::Buffer>(ctx, uint64_t(groups) * 4);
  vk::Buffer& counts = seq.scratch(uint64_t(groups) * 4);
  vk::Buffer total(ctx, 4);
  seq.fill(*bitmap, 0);
  const std::string name = op_name(d);
  seq.dispatch_items(ctx.kernel("kmap_down_mark"), {keys, *bitmap, *d.parent, *d.offset}, parent_push(grid, d), d.n_in, name);
  seq.dispatch_items(ctx.kernel("kmap_down_bits"), {*bitmap, counts}, groups, groups, name);
  exclusive_scan(seq, counts, *first_row, groups, total);
  seq.run();  // the output site count sizes the map
  total.download(&d.n_out, 4);

  d.out_keys = std::make_shared<vk::Buffer>(ctx, uint64_t(d.n_out) * 4);
  vk::Buffer& bits = seq.adopt(std::move(bitmap));
  vk::Buffer& rows = seq.adopt(std::move(first_row));
  seq.dispatch_items(ctx.kernel("kmap_down_bitmap_keys"), {bits, rows, *d.out_keys}, groups, groups, name);
  seq.dispatch_items(ctx.kernel("kmap_down_rank"), {*d.parent, bits, rows}, d.n_in, d.n_in, name);
}

// Slots of the parent-key set: at least 1.5 per input site, so even when every site has its own parent the
// set stays under two-thirds full (probes stay short).
uint32_t parent_capacity(uint32_t n) {
  if (n > (1u << 30)) throw Error("pooling: more than 2^30 sites");
  return std::bit_ceil(std::max<uint32_t>(n + n / 2, 16));
}

// Inserts the parents into a hash set (kmap_down_insert.comp), lists its keys as (key, slot) pairs
// (kmap_down_compact.comp), runs, sorts the pairs by key and turns every site's slot into its parent's row.
void hashed_parents(vk::Sequence& seq, vk::Buffer& keys, const ref::Grid& grid, DeviceDownsample& d) {
  vk::Context& ctx = seq.context();
  const uint32_t capacity = parent_capacity(d.n_in);
  vk::Buffer& table_keys = seq.scratch(uint64_t(capacity) * 4);
  auto pairs = std::make_unique<vk::Buffer>(ctx, uint64_t(std::max(d.n_in, 1u)) * 8);  // at most one parent per site
  vk::Buffer count(ctx, 4);
  seq.fill(table_keys, 0xFFFFFFFFu);
  seq.fill(count, 0);
  struct InsertPush { ParentPush parent; uint32_t mask; };
  const std::string name = op_name(d);
  seq.dispatch_items(ctx.kernel("kmap_down_insert"), {keys, table_keys, *d.parent, *d.offset},
                     InsertPush{parent_push(grid, d), capacity - 1}, d.n_in, name);
  constexpr uint32_t kCompactRun = 32;  // slots per invocation (RUN in the shader)
  seq.dispatch_items(ctx.kernel("kmap_down_compact"), {table_keys, *pairs, count}, capacity,
                     (capacity + kCompactRun - 1) / kCompactRun, name);
  seq.run();  // the output site count sizes the sort and the map
  count.download(&d.n_out, 4);

  vk::Buffer& sorted = seq.adopt(std::move(pairs));
  sort_pairs(seq, sorted, d.n_out, 0, grid_key_bits(d.out_grid.volume()));
  d.out_keys = std::make_shared<vk::Buffer>(ctx, uint64_t(d.n_out) * 4);
  vk::Buffer& slot_row = seq.scratch(uint64_t(capacity) * 4);
  seq.dispatch_items(ctx.kernel("kmap_down_rows"), {sorted, *d.out_keys, slot_row}, d.n_out, d.n_out, name);
  seq.dispatch_items(ctx.kernel("kmap_down_parent"), {*d.parent, slot_row}, d.n_in, d.n_in, name);
}

}  // namespace

DeviceDownsample downsample(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const ref::Grid& grid,
                            const ref::KernelShape& stride, PoolingPath path) {
  vk::Context& ctx = seq.context();
  DeviceDownsample d;
  d.stride = stride;
  d.out_grid = ref::downsampled_grid(grid, stride);
  d.n_in = n;
  d.parent = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 4);
  d.offset = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 4);
  if (path == PoolingPath::automatic) path = use_bitmap(ctx, n, d.out_grid) ? PoolingPath::bitmap : PoolingPath::hashed;
  if (path == PoolingPath::bitmap && bitmap_words(d.out_grid) * 4 > ctx.limits().max_storage_buffer_range)
    throw Error("pooling: the coarse grid's bitmap exceeds the device's binding limit");
  if (path == PoolingPath::bitmap) bitmap_parents(seq, keys, grid, d);
  else hashed_parents(seq, keys, grid, d);

  d.map = make_map(ctx, d.n_out, uint32_t(stride.volume()));
  seq.fill(*d.map.table, 0xFFFFFFFFu);
  struct TablePush { uint32_t n, K, out_first, out_count; };
  vk::Kernel& table = ctx.kernel("kmap_down_table");
  for (const vk::ElementRange& r : vk::row_ranges(ctx, d.n_out, {d.map.K * 4u}))  // a scatter: one pass per window
    seq.dispatch_items(table, {*d.parent, *d.offset, vk::rows_of(*d.map.table, r, d.map.K * 4u)},
                       TablePush{n, d.map.K, uint32_t(r.first), uint32_t(r.count)}, n, op_name(d));
  return d;
}

}  // namespace flow4d::ops
