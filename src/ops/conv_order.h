#pragma once
// The order a tiled conv visits its output rows in (host_ref/conv_tiles.h): per offset group, the rows
// sorted by which of the group's offsets they read (shaders/kmap_masks.comp, then the radix sort), so a
// tile of rows skips the offsets none of its rows reads. CPU twin: ref::conv_row_order.
#include "ops/kernel_map.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// Records the orders of `map` into map.orders. Leaves them empty (the conv keeps the natural order) for
// kernels of fewer than 4 offsets, where the order was measured to cost more than it saves, and where the
// map or its orders cannot be bound whole, which the ordered conv needs. FLOW4D_CONV_ORDER=natural leaves
// every map in the natural order, for comparisons.
void order_rows(vk::Sequence& seq, DeviceKernelMap& map);

// False under FLOW4D_CONV_ORDER=natural (an unknown value is an error naming the two).
bool conv_row_orders_enabled(const vk::Context& ctx);

// Whether a conv walking a map's row orders spreads its workgroups over the rows
// (shaders/common/spread_groups.glsl, ref::spread_group). On a CPU device: lavapipe gives each thread
// one contiguous share of a dispatch's workgroups, and in mask order one share's rows cost more than
// another's. Not on a GPU, whose scheduler hands out workgroups as earlier ones finish. FLOW4D_CONV_GROUPS=
// spread|linear replaces the choice (read per call, for comparisons and the test that holds the two to the
// same bits).
bool spreads_row_groups(const vk::Context& ctx);

// Whether a conv of `cout` output channels over `map` walks the map's orders: they exist, and the output
// rows fit one binding and one dispatch (of workgroups of `rows_per_group` rows).
bool uses_row_orders(vk::Context& ctx, const DeviceKernelMap& map, uint32_t cout, uint32_t rows_per_group = 16);

}  // namespace flow4d::ops
