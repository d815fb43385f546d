#include "ops/occupancy_bitmap.h"

#include "ops/scan.h"

namespace flow4d::ops {

uint64_t bitmap_words(const core::Grid& grid) {
  const uint64_t cells_per_group = 32ull * kBitmapGroupWords;
  return (grid.volume() + cells_per_group - 1) / cells_per_group * kBitmapGroupWords;
}

bool bitmap_fits(const vk::Context& ctx, const core::Grid& grid) {
  return bitmap_words(grid) * 4 <= ctx.limits().max_storage_buffer_range;
}

bool bitmap_pays(uint32_t n, const core::Grid& grid) { return bitmap_words(grid) <= 8ull * n + (1u << 20); }

DeviceBitmap record_bitmap(vk::Sequence& seq, const core::Grid& grid) {
  DeviceBitmap b;
  b.words = uint32_t(bitmap_words(grid));
  b.groups = b.words / kBitmapGroupWords;
  b.bits = &seq.scratch(uint64_t(b.words) * 4);
  b.first_row = &seq.scratch(uint64_t(b.groups) * 4);
  seq.fill(*b.bits, 0);
  return b;
}

void record_bitmap_rows(vk::Sequence& seq, const DeviceBitmap& bitmap, vk::BufferRange total, vk::Buffer& keys,
                        const std::string& name) {
  vk::Context& ctx = seq.context();
  vk::Buffer& group_counts = seq.scratch(uint64_t(bitmap.groups) * 4);
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_bits), {*bitmap.bits, group_counts}, bitmap.groups, bitmap.groups,
                     name);
  exclusive_scan(seq, group_counts, *bitmap.first_row, bitmap.groups, total);
  seq.dispatch_items(ctx.kernel(shaders::kmap_down_bitmap_keys), {*bitmap.bits, *bitmap.first_row, keys}, bitmap.groups,
                     bitmap.groups, name);
}

}  // namespace flow4d::ops
