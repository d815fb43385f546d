#include "ops/sort.h"

#include <algorithm>
#include <bit>

#include "flow4d/error.h"
#include "ops/scan.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
constexpr uint32_t kItems = 16;        // ITEMS in common/radix.glsl
constexpr uint32_t kRadix = 16;        // 4-bit digits
constexpr uint32_t kInvocations = 64;  // per workgroup, fewer on a device that has fewer
}  // namespace

uint32_t sort_capacity(uint32_t n) {
  if (n > (1u << 31)) throw Error("sort: more than 2^31 items");
  return std::max(1024u, std::bit_ceil(std::max(n, 1u)));
}

uint32_t grid_key_bits(uint64_t volume) {
  if (volume >= 0xFFFFFFFFull)
    throw Error("sort: a grid of " + std::to_string(volume) + " cells has more keys than 32 bits hold");
  return std::max(1u, uint32_t(std::bit_width(volume)));
}

void sort_pairs(vk::Sequence& seq, vk::Buffer& pairs, uint32_t n, uint32_t max_invocations, uint32_t key_bits) {
  if (pairs.size() < uint64_t(n) * 8) throw Error("sort: pair buffer smaller than n pairs");
  if (key_bits == 0 || key_bits > 32) throw Error("sort: key_bits must be 1 .. 32");
  if (n <= 1) return;
  vk::Context& ctx = seq.context();
  uint32_t wg = std::min(kInvocations, ctx.limits().max_workgroup_invocations);
  if (max_invocations) wg = std::min(wg, max_invocations);
  wg = std::max(kRadix, std::bit_floor(wg));  // the scatter's per-digit scan runs on RADIX invocations
  const uint32_t tile = wg * kItems, tiles = (n + tile - 1) / tile;
  vk::Buffer& other = seq.scratch(uint64_t(n) * 8);
  vk::Buffer& counts = seq.scratch(uint64_t(kRadix) * tiles * 4);
  vk::Buffer& offsets = seq.scratch(uint64_t(kRadix) * tiles * 4);
  vk::Buffer& total = seq.scratch(4);
  vk::Buffer& invocation_counts = seq.scratch(uint64_t(tiles) * wg * 16);
  vk::Kernel& count = ctx.kernel(shaders::radix_count, {wg});
  vk::Kernel& scatter = ctx.kernel(shaders::radix_scatter, {wg});
  struct Push {
    uint32_t n, shift, tiles;
  };
  vk::Buffer* from = &pairs;
  vk::Buffer* to = &other;
  const uint32_t passes = (key_bits + 3) / 4;
  if (passes % 2) {  // start from the copy, so that the last pass writes `pairs`
    seq.copy(pairs, other, uint64_t(n) * 8);
    std::swap(from, to);
  }
  for (uint32_t shift = 0; shift < 4 * passes; shift += 4) {
    const Push p{n, shift, tiles};
    seq.dispatch_groups(count, {*from, counts, invocation_counts}, p, tiles, "sort count");
    exclusive_scan(seq, counts, offsets, kRadix * tiles, total);
    seq.dispatch_groups(scatter, {*from, offsets, invocation_counts, *to}, p, tiles, "sort");
    std::swap(from, to);
  }
}

}  // namespace flow4d::ops
