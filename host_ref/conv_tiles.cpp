#include "host_ref/conv_tiles.h"

#include <algorithm>
#include <bit>
#include <numeric>

#include "flow4d/error.h"

namespace flow4d::ref {

std::vector<OffsetGroup> offset_groups(uint32_t K) {
  const uint32_t n = (K + kMaxGroupOffsets - 1) / kMaxGroupOffsets;
  std::vector<OffsetGroup> groups;
  for (uint32_t i = 0; i < n; ++i) {
    const uint32_t first = K * i / n, end = K * (i + 1) / n;
    groups.push_back({first, end - first});
  }
  return groups;
}

uint32_t offset_mask(const KernelMap& m, uint32_t o, OffsetGroup g) {
  if (g.count > 32 || g.first + g.count > m.K)
    throw Error("offset_mask: offset group outside the kernel or wider than 32");
  uint32_t mask = 0;
  for (uint32_t j = 0; j < g.count; ++j)
    if (m.at(o, g.first + j) >= 0) mask |= 1u << j;
  return mask;
}

std::vector<uint32_t> conv_row_order(const KernelMap& m, OffsetGroup g) {
  std::vector<uint32_t> mask(m.n_out);
  for (uint32_t o = 0; o < m.n_out; ++o) mask[o] = offset_mask(m, o, g);
  std::vector<uint32_t> order(m.n_out);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return mask[a] < mask[b]; });
  return order;
}

uint64_t issued_pairs(const KernelMap& m, OffsetGroup g, std::span<const uint32_t> order, uint32_t tile) {
  if (tile == 0) throw Error("issued_pairs: tile must be at least one row");
  if (!order.empty() && order.size() != m.n_out) throw Error("issued_pairs: order does not cover the output rows");
  uint64_t issued = 0;
  for (uint32_t first = 0; first < m.n_out; first += tile) {
    const uint32_t rows = std::min(tile, m.n_out - first);
    uint32_t union_mask = 0;
    for (uint32_t r = 0; r < rows; ++r) union_mask |= offset_mask(m, order.empty() ? first + r : order[first + r], g);
    issued += uint64_t(rows) * uint32_t(std::popcount(union_mask));
  }
  return issued;
}

uint32_t spread_group(uint32_t g, uint32_t n) {
  const uint32_t rows = (n + kSpreadColumns - 1) / kSpreadColumns;
  const uint32_t full_columns = n - (rows - 1) * kSpreadColumns;  // columns holding a last-row entry
  uint32_t column, row;
  if (g < full_columns * rows) {
    column = g / rows;
    row = g % rows;
  } else {  // the columns one entry shorter
    const uint32_t h = g - full_columns * rows;
    column = full_columns + h / (rows - 1);
    row = h % (rows - 1);
  }
  return row * kSpreadColumns + column;
}

uint64_t real_pairs(const KernelMap& m) {
  return uint64_t(std::count_if(m.table.begin(), m.table.end(), [](int32_t i) { return i >= 0; }));
}

}  // namespace flow4d::ref
