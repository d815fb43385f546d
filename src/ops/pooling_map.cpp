// ops::downsample: a pooling's output sites and maps without sorting its input sites. The output order is
// ascending key (ref::downsample), so what has to be ordered is the distinct parents only: either ranked
// straight off an occupancy bitmap of the coarse grid, or, where that bitmap would be large, collected in a
// hash set and sorted.
#include <algorithm>
#include <bit>

#include "flow4d/error.h"
#include "ops/grid_spec.h"
#include "ops/kernel_map.h"
#include "ops/occupancy_bitmap.h"
#include "ops/scan.h"
#include "ops/sort.h"
#include "ops/tail_fill.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {

// The specialization constants pool_parent.glsl divides by (it derives the output grid from them, as
// ref::downsampled_grid does).
std::vector<uint32_t> parent_spec(const core::Grid& grid, const DeviceDownsample& d) {
  const core::KernelShape& s = d.stride;
  return with_grid({uint32_t(s.k[0]), uint32_t(s.k[1]), uint32_t(s.k[2]), uint32_t(s.k[3])}, grid);
}

std::string op_name(const DeviceDownsample& d) { return "kernel map down " + d.stride.str(); }

// Records one bitmap pooling of the sites in `in_keys` (their count in counts[level], at most `bound`):
// marks the parents (kmap_down_mark.comp), counts and scans them per group of words (kmap_down_bits.comp)
// into counts[level + 1], lists the output keys (kmap_down_bitmap_keys.comp) and turns each site's parent
// key into its row (kmap_down_rank.comp). No step needs a count on the host, so poolings chain. A parent
// row at or past `out_limit` (the output's guessed size) is dropped. With `out_limit` rows known up front
// (a guessed size) and a table that binds whole, the rank pass writes the map as well (d.map).
void record_bitmap_pooling(vk::Sequence& seq, vk::Buffer& in_keys, const core::Grid& in_grid, uint32_t bound,
                           vk::Buffer& counts, uint32_t level, uint32_t out_limit, DeviceDownsample& d) {
  vk::Context& ctx = seq.context();
  const DeviceBitmap bitmap = record_bitmap(seq, d.out_grid);
  d.parent = std::make_unique<vk::Buffer>(ctx, uint64_t(bound) * 4);
  d.offset = std::make_unique<vk::Buffer>(ctx, uint64_t(bound) * 4);
  const uint32_t out_bound = uint32_t(std::min<uint64_t>(bound, d.out_grid.volume()));
  d.out_keys = std::make_shared<vk::Buffer>(ctx, uint64_t(out_bound) * 4);
  struct MarkPush {
    uint32_t level;
  };
  const std::string name = op_name(d);
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_mark, parent_spec(in_grid, d)),
                     {in_keys, *bitmap.bits, *d.parent, *d.offset, counts}, MarkPush{level}, bound, name);
  record_bitmap_rows(seq, bitmap, vk::BufferRange(counts, 4ull * (level + 1), 4), *d.out_keys, name);
  struct RankPush {
    uint32_t level, out_limit;
  };
  const uint32_t K = uint32_t(d.stride.volume());
  if (out_limit != UINT32_MAX && uint64_t(out_limit) * K * 4 <= ctx.limits().max_storage_buffer_range) {
    d.map = make_map(ctx, out_limit, K);
    seq.fill(*d.map.table, 0xFFFFFFFFu);
    seq.dispatch_items(ctx.kernel(shaders::kmap_down_rank, {K}),
                       {*d.parent, *bitmap.bits, *bitmap.first_row, counts, *d.offset, *d.map.table},
                       RankPush{level, out_limit}, bound, name);
    return;
  }
  // The table comes later (record_table). The parents, which this pass writes anyway, stand in for the
  // unused bindings, so no other buffer is marked written.
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_rank),
                     {*d.parent, *bitmap.bits, *bitmap.first_row, counts, *d.parent, *d.parent},
                     RankPush{level, out_limit}, bound, name);
}

// Bitmap poolings of `n` sites (at most n where the count is on the device) by strides[0], of the result
// by strides[1], ..., recorded, not run: counts[l] (on the device) will hold level l's site count. With
// `sizes` (sizes[l]: level l's guessed size; sizes[0] at most n) each pooled level's size is first clamped
// to what its buffers hold, each parent past its level's size is dropped and each level's keys past its
// count are NO_KEY, so the levels can be used at those sizes.
struct RecordedChain {
  std::vector<DeviceDownsample> levels;
  std::shared_ptr<vk::Buffer> counts;
};
RecordedChain record_bitmap_chain(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                  const std::vector<core::KernelShape>& strides, vk::Buffer* device_count,
                                  std::vector<uint32_t>* sizes) {
  vk::Context& ctx = seq.context();
  RecordedChain c;
  c.counts = std::make_shared<vk::Buffer>(ctx, 4ull * (strides.size() + 1));
  if (device_count)
    seq.copy(*device_count, *c.counts, 4);
  else
    seq.fill(*c.counts, n, 4, 0);
  c.levels.resize(strides.size());
  vk::Buffer* in_keys = &keys;
  core::Grid in_grid = grid;
  uint32_t bound = n;  // what the level's buffers hold
  for (size_t l = 0; l < strides.size(); ++l) {
    DeviceDownsample& d = c.levels[l];
    d.stride = strides[l];
    d.out_grid = ref::downsampled_grid(in_grid, d.stride);
    const uint32_t out_bound = uint32_t(std::min<uint64_t>(bound, d.out_grid.volume()));  // record_bitmap_pooling's
    if (sizes) (*sizes)[l + 1] = std::min((*sizes)[l + 1], out_bound);
    const uint32_t out_limit = sizes ? (*sizes)[l + 1] : UINT32_MAX;
    record_bitmap_pooling(seq, *in_keys, in_grid, bound, *c.counts, uint32_t(l), out_limit, d);
    in_keys = d.out_keys.get();
    in_grid = d.out_grid;
    bound = out_bound;
    if (sizes) fill_tail(seq, *c.counts, uint32_t(l + 1), *d.out_keys, (*sizes)[l + 1], 0xFFFFFFFFu);
  }
  return c;
}

// The same, run: one submission and one host wait for all their site counts.
std::vector<DeviceDownsample> bitmap_chain(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                           const std::vector<core::KernelShape>& strides, vk::Buffer* device_count) {
  RecordedChain c = record_bitmap_chain(seq, keys, n, grid, strides, device_count, nullptr);
  seq.run();  // the site counts size the maps
  const std::vector<uint32_t> sites = c.counts->download_as<uint32_t>(strides.size() + 1);
  for (size_t l = 0; l < c.levels.size(); ++l) {
    c.levels[l].n_in = sites[l];
    c.levels[l].n_out = sites[l + 1];
  }
  return std::move(c.levels);
}

// Slots of the parent-key set: at least 1.5 per input site, so even when every site has its own parent the
// set stays under two-thirds full (probes stay short).
uint32_t parent_capacity(uint32_t n) {
  if (n > (1u << 30)) throw Error("pooling: more than 2^30 sites");
  return std::bit_ceil(std::max<uint32_t>(n + n / 2, 16));
}

// Inserts the parents into a hash set (kmap_down_insert.comp), lists its keys as (key, slot) pairs
// (kmap_down_compact.comp), runs, sorts the pairs by key and turns every site's slot into its parent's row.
void hashed_parents(vk::Sequence& seq, vk::Buffer& keys, const core::Grid& grid, DeviceDownsample& d) {
  vk::Context& ctx = seq.context();
  const uint32_t capacity = parent_capacity(d.n_in);
  vk::Buffer& table_keys = seq.scratch(uint64_t(capacity) * 4);
  auto pairs = std::make_unique<vk::Buffer>(ctx, uint64_t(std::max(d.n_in, 1u)) * 8);  // at most one parent per site
  vk::Buffer count(ctx, 4);
  seq.fill(table_keys, 0xFFFFFFFFu);
  seq.fill(count, 0);
  struct InsertPush {
    uint32_t n, mask;
  };
  const std::string name = op_name(d);
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_insert, parent_spec(grid, d)),
                     {keys, table_keys, *d.parent, *d.offset}, InsertPush{d.n_in, capacity - 1}, d.n_in, name);
  constexpr uint32_t kCompactRun = 32;  // slots per invocation (RUN in the shader)
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_compact), {table_keys, *pairs, count}, capacity,
                     (capacity + kCompactRun - 1) / kCompactRun, name);
  seq.run();  // the output site count sizes the sort and the map
  count.download(&d.n_out, 4);

  vk::Buffer& sorted = seq.adopt(std::move(pairs));
  sort_pairs(seq, sorted, d.n_out, 0, grid_key_bits(d.out_grid.volume()));
  d.out_keys = std::make_shared<vk::Buffer>(ctx, uint64_t(d.n_out) * 4);
  vk::Buffer& slot_row = seq.scratch(uint64_t(capacity) * 4);
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_rows), {sorted, *d.out_keys, slot_row}, d.n_out, d.n_out, name);
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_parent), {*d.parent, slot_row}, d.n_in, d.n_in, name);
}

// The map out -> in of a pooling whose rows are known (kmap_down_table.comp).
void record_table(vk::Sequence& seq, DeviceDownsample& d) {
  vk::Context& ctx = seq.context();
  d.map = make_map(ctx, d.n_out, uint32_t(d.stride.volume()));
  seq.fill(*d.map.table, 0xFFFFFFFFu);
  struct TablePush {
    uint32_t n, K, out_first, out_count;
  };
  vk::Kernel& table = ctx.kernel(shaders::kmap_down_table);
  for (const vk::ElementRange& r : vk::row_ranges(ctx, d.n_out, {d.map.K * 4u}))  // a scatter: one pass per window
    seq.dispatch_items(table, {*d.parent, *d.offset, vk::rows_of(*d.map.table, r, d.map.K * 4u)},
                       TablePush{d.n_in, d.map.K, uint32_t(r.first), uint32_t(r.count)}, d.n_in, op_name(d));
}

}  // namespace

DeviceDownsample downsample(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                            const core::KernelShape& stride, PoolingPath path) {
  vk::Context& ctx = seq.context();
  const core::Grid out_grid = ref::downsampled_grid(grid, stride);
  if (path == PoolingPath::automatic)
    // Besides its own cost, the hashed path needs a host wait of its own; the bitmap's chains with the next level's.
    path = bitmap_fits(ctx, out_grid) && bitmap_pays(n, out_grid) ? PoolingPath::bitmap : PoolingPath::hashed;
  if (path == PoolingPath::bitmap && !bitmap_fits(ctx, out_grid))
    throw Error("pooling: the coarse grid's bitmap exceeds the device's binding limit");
  DeviceDownsample d;
  if (path == PoolingPath::bitmap) {
    d = std::move(bitmap_chain(seq, keys, n, grid, {stride}, nullptr).front());
  } else {
    d.stride = stride;
    d.out_grid = out_grid;
    d.n_in = n;
    d.parent = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 4);
    d.offset = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 4);
    hashed_parents(seq, keys, grid, d);
  }
  record_table(seq, d);
  return d;
}

namespace {
// The leading strides whose levels take the bitmap path at their site counts' upper bounds.
std::vector<core::KernelShape> bitmap_strides(vk::Context& ctx, uint32_t n, const core::Grid& grid,
                                              const std::vector<core::KernelShape>& strides) {
  std::vector<core::KernelShape> leading;
  core::Grid g = grid;
  uint64_t bound = n;
  for (const core::KernelShape& s : strides) {
    const core::Grid out = ref::downsampled_grid(g, s);
    if (!bitmap_fits(ctx, out) || !bitmap_pays(uint32_t(bound), out)) break;
    leading.push_back(s);
    bound = std::min(bound, out.volume());
    g = out;
  }
  return leading;
}
}  // namespace

std::vector<DeviceDownsample> downsample_chain(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                               const std::vector<core::KernelShape>& strides,
                                               vk::Buffer* device_count) {
  const std::vector<core::KernelShape> leading = bitmap_strides(seq.context(), n, grid, strides);
  if (leading.empty()) return {};
  std::vector<DeviceDownsample> chain = bitmap_chain(seq, keys, n, grid, leading, device_count);
  for (DeviceDownsample& d : chain) record_table(seq, d);
  return chain;
}

std::vector<uint32_t> pooled_site_counts(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                         const std::vector<core::KernelShape>& strides, vk::Buffer& device_count) {
  if (bitmap_strides(seq.context(), n, grid, strides).size() != strides.size()) return {};
  const RecordedChain c = record_bitmap_chain(seq, keys, n, grid, strides, &device_count, nullptr);
  seq.run();
  return c.counts->download_as<uint32_t>(strides.size() + 1);
}

SizedChain downsample_chain_sized(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                  const std::vector<core::KernelShape>& strides, vk::Buffer& device_count,
                                  std::vector<uint32_t> sizes) {
  if (sizes.size() != strides.size() + 1) throw Error("downsample_chain_sized: one size per level");
  if (bitmap_strides(seq.context(), n, grid, strides).size() != strides.size()) return {};
  sizes[0] = std::min(sizes[0], n);  // level 0's keys hold n; the chain clamps the pooled levels
  RecordedChain c = record_bitmap_chain(seq, keys, n, grid, strides, &device_count, &sizes);
  for (size_t l = 0; l < c.levels.size(); ++l) {
    c.levels[l].n_in = sizes[l];
    c.levels[l].n_out = sizes[l + 1];
    if (!c.levels[l].map.table) record_table(seq, c.levels[l]);  // else the rank pass wrote it
  }
  return {std::move(c.levels), std::move(sizes), std::move(c.counts)};
}

}  // namespace flow4d::ops
