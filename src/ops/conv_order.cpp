#include "ops/conv_order.h"

#include <algorithm>

#include <cstdlib>
#include <cstring>
#include <string>

#include "flow4d/error.h"
#include "ops/sort.h"
#include "ops/sparse_conv.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
bool fits_one_binding(vk::Context& ctx, uint64_t bytes) { return bytes <= ctx.limits().max_storage_buffer_range; }
}  // namespace

// FLOW4D_CONV_ORDER=natural turns the orders off, for measuring what they buy (bench/, docs/architecture.md).
bool conv_row_orders_enabled(const vk::Context& ctx) {
  const std::string& v = ctx.runtime().conv_order;
  if (v.empty() || v == "sorted") return true;
  if (v == "natural") return false;
  throw Error("FLOW4D_CONV_ORDER='" + v + "': use sorted or natural");
}

bool spreads_row_groups(const vk::Context& ctx) {
  const std::string& v = ctx.runtime().conv_groups;
  if (v.empty()) return ctx.info().type == "CPU";
  if (v == "spread") return true;
  if (v == "linear") return false;
  throw Error("FLOW4D_CONV_GROUPS='" + v + "': use spread or linear");
}

void order_rows(vk::Sequence& seq, DeviceKernelMap& map) {
  vk::Context& ctx = seq.context();
  map.orders.clear();
  const bool fits =
      fits_one_binding(ctx, uint64_t(map.n_out) * map.K * 4) && fits_one_binding(ctx, uint64_t(map.n_out) * 8);
  if (!conv_row_orders_enabled(ctx) || !ref::walks_in_mask_order(map.K) || map.n_out == 0 || !fits) return;
  struct Push {
    uint32_t n, K, first, count, live_index;
  };
  vk::Kernel& masks = ctx.kernel(shaders::kmap_masks);
  const uint32_t live_index = map.live ? map.live.index : UINT32_MAX;
  for (const ref::OffsetGroup& g : ref::offset_groups(map.K)) {
    RowOrder order{g, std::make_unique<vk::Buffer>(ctx, uint64_t(map.n_out) * 8)};
    vk::Buffer& live = map.live ? *map.live.counts : *map.table;  // no live count: an unread binding
    seq.dispatch_items(masks, {*map.table, *order.pairs, live}, Push{map.n_out, map.K, g.first, g.count, live_index},
                       map.n_out, "conv row order");
    // Bit `count` marks a padded row, which sorts last; without padding the masks' bits are enough (one
    // radix pass fewer for an 8-offset map).
    sort_pairs(seq, *order.pairs, map.n_out, 0, g.count + (map.live ? 1 : 0));
    map.orders.push_back(std::move(order));
  }
}

bool uses_row_orders(vk::Context& ctx, const DeviceKernelMap& map, uint32_t cout, uint32_t rows_per_group) {
  // Row groups go along y or x (ConvVariant::cols): the smaller limit holds for both.
  const auto& count = ctx.limits().max_workgroup_count;
  const uint64_t rows_per_dispatch = uint64_t(std::min(count[0], count[1])) * rows_per_group;
  return !map.orders.empty() && fits_one_binding(ctx, uint64_t(map.n_out) * cout * 4) && map.n_out <= rows_per_dispatch;
}

}  // namespace flow4d::ops
