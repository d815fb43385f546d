#include "ops/kernel_map.h"

#include "flow4d/error.h"
#include "ops/sort.h"
#include "ops/unique_runs.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
DeviceKernelMap make_map(vk::Context& ctx, uint32_t n_out, uint32_t K) {
  DeviceKernelMap m;
  m.n_out = n_out;
  m.K = K;
  m.table = std::make_unique<vk::Buffer>(ctx, uint64_t(n_out) * K * 4);
  return m;
}
}  // namespace

DeviceKernelMap submanifold_map(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const ref::Grid& grid,
                                const HashTable& hash, const ref::KernelShape& kernel) {
  ref::check_submanifold_kernel(kernel);
  vk::Context& ctx = seq.context();
  DeviceKernelMap m = make_map(ctx, n, uint32_t(kernel.volume()));
  struct Push { uint32_t grid[4]; int32_t kernel[4]; uint32_t n, K, mask; };
  const Push whole{{grid.x, grid.y, grid.z, grid.t}, {kernel.k[0], kernel.k[1], kernel.k[2], kernel.k[3]}, n, m.K, hash.mask()};
  const std::string name = "kernel map " + kernel.str();
  if (m.K > 1 && uint64_t(n) * m.K * 4 <= ctx.limits().max_storage_buffer_range) {
    // Half the queries, each answer written twice (kmap_submanifold_mirror.comp); the mirrored writes go
    // anywhere in the table, so it is bound whole.
    seq.fill(*m.table, 0xFFFFFFFFu);
    seq.dispatch_items(ctx.kernel("kmap_submanifold_mirror"), {keys, *hash.keys, *hash.rows, *m.table}, whole,
                       uint64_t(n) * ((m.K - 1) / 2 + 1), name);
    return m;
  }
  vk::Kernel& k = ctx.kernel("kmap_submanifold");
  for (const vk::ElementRange& r : vk::row_ranges(ctx, n, {4u, m.K * 4u})) {  // the hash table is bound whole
    Push p = whole;
    p.n = uint32_t(r.count);
    seq.dispatch_items(k, {vk::rows_of(keys, r, 4), *hash.keys, *hash.rows, vk::rows_of(*m.table, r, m.K * 4u)}, p,
                       r.count * m.K, name);
  }
  return m;
}

DeviceDownsample downsample(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const ref::Grid& grid,
                            const ref::KernelShape& stride) {
  vk::Context& ctx = seq.context();
  DeviceDownsample d;
  d.stride = stride;
  d.out_grid = ref::downsampled_grid(grid, stride);
  d.n_in = n;
  const uint32_t capacity = sort_capacity(n);
  vk::Buffer& pairs = seq.scratch(uint64_t(capacity) * 8);
  vk::Buffer& starts = seq.scratch(uint64_t(n + 1) * 4);
  vk::Buffer count(ctx, 4);  // read after run(), which releases scratch buffers
  d.out_keys = std::make_shared<vk::Buffer>(ctx, uint64_t(n) * 4);
  d.parent = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 4);
  d.offset = std::make_unique<vk::Buffer>(ctx, uint64_t(n) * 4);
  seq.fill(pairs, 0xFFFFFFFFu);
  struct Push { uint32_t grid[4], out_grid[4]; int32_t stride[4]; uint32_t n; };
  const Push p{{grid.x, grid.y, grid.z, grid.t},
               {d.out_grid.x, d.out_grid.y, d.out_grid.z, d.out_grid.t},
               {stride.k[0], stride.k[1], stride.k[2], stride.k[3]}, n};
  const std::string name = "kernel map down " + stride.str();
  seq.dispatch_items(ctx.kernel("kmap_down_keys"), {keys, pairs, *d.offset}, p, n, name);
  sort_pairs(seq, pairs, n, 0, grid_key_bits(d.out_grid.volume()));
  unique_runs(seq, pairs, capacity, n, {d.out_keys.get(), &starts, d.parent.get(), count});
  seq.run();  // the output site count sizes the map
  count.download(&d.n_out, 4);

  d.map = make_map(ctx, d.n_out, uint32_t(stride.volume()));
  seq.fill(*d.map.table, 0xFFFFFFFFu);
  struct TablePush { uint32_t n, K, out_first, out_count; };
  vk::Kernel& table = ctx.kernel("kmap_down_table");
  for (const vk::ElementRange& r : vk::row_ranges(ctx, d.n_out, {d.map.K * 4u}))  // a scatter: one pass per window
    seq.dispatch_items(table, {*d.parent, *d.offset, vk::rows_of(*d.map.table, r, d.map.K * 4u)},
                       TablePush{n, d.map.K, uint32_t(r.first), uint32_t(r.count)}, n, name);
  return d;
}

DeviceKernelMap inverse_map(vk::Sequence& seq, const DeviceDownsample& down) {
  vk::Context& ctx = seq.context();
  DeviceKernelMap m = make_map(ctx, down.n_in, down.map.K);
  struct Push { uint32_t n, K; };
  vk::Kernel& k = ctx.kernel("kmap_inverse");
  for (const vk::ElementRange& r : vk::row_ranges(ctx, down.n_in, {4u, m.K * 4u}))
    seq.dispatch_items(k, {vk::rows_of(*down.parent, r, 4), vk::rows_of(*down.offset, r, 4), vk::rows_of(*m.table, r, m.K * 4u)},
                       Push{uint32_t(r.count), m.K}, r.count * m.K, "kernel map inverse " + down.stride.str());
  return m;
}

}  // namespace flow4d::ops
