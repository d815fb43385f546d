#pragma once
// How a tiled conv walks its output rows. A GPU conv computes a tile of consecutive rows at once and can
// skip an offset only when no row of the tile reads through it, so the pairs it issues are, per tile, its
// rows times the offsets any of them reads. Visiting the rows sorted by their offset masks puts rows that
// read the same offsets in the same tile. A kernel of many offsets (27 for 3x3x3x1) has too many distinct
// masks for that, so its offsets are split into groups of at most 9 (a 3x3x3x1 kernel's three planes),
// each walked in its own order, one pass after the other. On the AV2 sample with lavapipe's 64-row tiles,
// groups of at most 16 issued 1.28x the real pairs, of 9 1.15x, of 7 1.09x; 9 was the fastest (7 pays
// for its extra passes, and splits the 8-offset pooling maps). Neither changes an output's own sum (offsets in ascending order, skipped ones
// contributing nothing), so the result does not depend on them.
#include <cstdint>
#include <span>
#include <vector>

#include "core/sparse.h"

namespace flow4d::ref {

using namespace core;

// Offsets first .. first + count - 1 of a kernel.
struct OffsetGroup {
  uint32_t first = 0, count = 0;
};

inline constexpr uint32_t kMaxGroupOffsets = 9;
// Kernels of fewer offsets keep the natural order: measured on lavapipe, sorting the 3-offset temporal
// convs' rows cost more than the 1.2-1.3x excess pairs it removes (docs/architecture.md).
inline constexpr uint32_t kMinOrderedOffsets = 4;
inline bool walks_in_mask_order(uint32_t K) { return K >= kMinOrderedOffsets; }

// The kernel's K offsets in ceil(K / 16) consecutive groups of near-equal size.
std::vector<OffsetGroup> offset_groups(uint32_t K);

// Bit j of row o's mask is set when o reads a neighbour through offset g.first + j.
uint32_t offset_mask(const KernelMap& m, uint32_t o, OffsetGroup g);

// The output rows stably sorted by their masks over group g (equal masks keep row order).
std::vector<uint32_t> conv_row_order(const KernelMap& m, OffsetGroup g);

// Pairs a conv over group g's offsets issues when it processes rows in tiles of `tile` consecutive
// entries of `order` (empty: the natural order): per tile, its rows times the offsets any of them reads.
uint64_t issued_pairs(const KernelMap& m, OffsetGroup g, std::span<const uint32_t> order, uint32_t tile);

// Pairs that are real: map entries that name an input row.
uint64_t real_pairs(const KernelMap& m);

// The row group that workgroup g of n takes when a conv spreads its workgroups over its rows
// (shaders/common/spread_groups.glsl): the row groups written row by row into a table of
// kSpreadColumns columns (the last row partial) and read column by column. A contiguous share of the
// workgroups, which is what each of lavapipe's threads takes, then holds every part of a mask order
// rather than one end of it.
inline constexpr uint32_t kSpreadColumns = 16;
uint32_t spread_group(uint32_t g, uint32_t n);

}  // namespace flow4d::ref
