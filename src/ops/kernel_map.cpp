#include "ops/kernel_map.h"

#include "flow4d/error.h"
#include "ops/grid_spec.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

DeviceKernelMap make_map(vk::Context& ctx, uint32_t n_out, uint32_t K) {
  DeviceKernelMap m;
  m.n_out = n_out;
  m.K = K;
  m.table = std::make_unique<vk::Buffer>(ctx, uint64_t(n_out) * K * 4);
  return m;
}

DeviceKernelMap submanifold_map(vk::Sequence& seq, vk::Buffer& keys, uint32_t n, const core::Grid& grid,
                                const HashTable& hash, const core::KernelShape& kernel) {
  ref::check_submanifold_kernel(kernel);
  vk::Context& ctx = seq.context();
  DeviceKernelMap m = make_map(ctx, n, uint32_t(kernel.volume()));
  struct Push {
    uint32_t n, mask;
  };
  const Push whole{n, hash.mask()};
  // The kernel and the grid are the shaders' specialization constants (common/submanifold_offset.glsl).
  const std::vector<uint32_t> spec =
      with_grid({uint32_t(kernel.k[0]), uint32_t(kernel.k[1]), uint32_t(kernel.k[2]), uint32_t(kernel.k[3])}, grid);
  const std::string name = "kernel map " + kernel.str();
  if (m.K > 1 && uint64_t(n) * m.K * 4 <= ctx.limits().max_storage_buffer_range) {
    // Half the queries, each answer written twice (kmap_submanifold_mirror.comp); the mirrored writes go
    // anywhere in the table, so it is bound whole.
    seq.fill(*m.table, 0xFFFFFFFFu);
    seq.dispatch_items(ctx.kernel(shaders::kmap_submanifold_mirror, spec), {keys, *hash.keys, *hash.rows, *m.table},
                       whole, uint64_t(n) * ((m.K - 1) / 2 + 1), name);
    return m;
  }
  vk::Kernel& k = ctx.kernel(shaders::kmap_submanifold, spec);
  for (const vk::ElementRange& r : vk::row_ranges(ctx, n, {4u, m.K * 4u})) {  // the hash table is bound whole
    Push p = whole;
    p.n = uint32_t(r.count);
    seq.dispatch_items(k, {vk::rows_of(keys, r, 4), *hash.keys, *hash.rows, vk::rows_of(*m.table, r, m.K * 4u)}, p,
                       r.count * m.K, name);
  }
  return m;
}

DeviceKernelMap inverse_map(vk::Sequence& seq, const DeviceDownsample& down) {
  vk::Context& ctx = seq.context();
  DeviceKernelMap m = make_map(ctx, down.n_in, down.map.K);
  struct Push {
    uint32_t n, K;
  };
  vk::Kernel& k = ctx.kernel(shaders::kmap_inverse);
  for (const vk::ElementRange& r : vk::row_ranges(ctx, down.n_in, {4u, m.K * 4u}))
    seq.dispatch_items(
        k, {vk::rows_of(*down.parent, r, 4), vk::rows_of(*down.offset, r, 4), vk::rows_of(*m.table, r, m.K * 4u)},
        Push{uint32_t(r.count), m.K}, r.count * m.K, "kernel map inverse " + down.stride.str());
  return m;
}

}  // namespace flow4d::ops
