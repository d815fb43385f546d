#pragma once
// An occupancy bitmap of a grid on the device: bit k of word w is cell 32 w + k. Its set cells become
// rows in ascending key order (canonical order, as ref::OccupancyBitmap ranks them) by counting the bits
// per group of words and scanning the counts; a cell's row is then its group's first row plus the bits
// before it (shaders/common/bitmap_rank.glsl). Bitmap poolings and bitmap voxelization share these steps.
#include <cstdint>
#include <string>

#include "core/sparse.h"
#include "vk/buffer.h"
#include "vk/context.h"
#include "vk/sequence.h"

namespace flow4d::ops {

inline constexpr uint32_t kBitmapGroupWords = 4;  // GROUP_WORDS in shaders/common/pool_bitmap.glsl

// The bitmap's words for `grid`, padded to whole groups.
uint64_t bitmap_words(const core::Grid& grid);
// Whether the bitmap binds whole on this device.
bool bitmap_fits(const vk::Context& ctx, const core::Grid& grid);
// Whether a pass over the bitmap's words costs less than sorting or hashing `n` keys of the grid (on
// lavapipe about 10 ns a word against 60 a key), or is small anyway (2^20 words, 4 MiB): at most 8 words a
// key. The CPU executor's builders use a rule of the same form over their 64-bit words.
bool bitmap_pays(uint32_t n, const core::Grid& grid);

struct DeviceBitmap {
  vk::Buffer* bits = nullptr;       // the words, zeroed when recorded
  vk::Buffer* first_row = nullptr;  // per group: the rows of the set bits before it
  uint32_t words = 0, groups = 0;
};

// A zeroed bitmap of `grid` in the sequence's scratch buffers (the caller checks bitmap_fits).
DeviceBitmap record_bitmap(vk::Sequence& seq, const core::Grid& grid);

// Once the bits are set: every group's first row (kmap_down_bits.comp and a scan), the number of set bits
// into `total` (4 bytes) and the set cells' keys, ascending, into `keys` (kmap_down_bitmap_keys.comp).
void record_bitmap_rows(vk::Sequence& seq, const DeviceBitmap& bitmap, vk::BufferRange total, vk::Buffer& keys,
                        const std::string& name);

}  // namespace flow4d::ops
