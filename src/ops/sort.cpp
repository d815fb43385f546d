#include "ops/sort.h"

#include <algorithm>
#include <bit>

#include "flow4d/error.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
constexpr uint32_t kChunk = 1024;  // the largest chunk sort_local.comp sorts in shared memory (512 invocations)
}

uint32_t sort_capacity(uint32_t n) {
  if (n > (1u << 31)) throw Error("sort: more than 2^31 items");
  return std::max(kChunk, std::bit_ceil(std::max(n, 1u)));
}

void sort_pairs(vk::Sequence& seq, vk::Buffer& pairs, uint32_t capacity, uint32_t max_invocations) {
  if (capacity < kChunk || !std::has_single_bit(capacity)) throw Error("sort: capacity must be a power of two >= 1024");
  if (pairs.size() < uint64_t(capacity) * 8) throw Error("sort: pair buffer smaller than its capacity");
  vk::Context& ctx = seq.context();
  // Devices guarantee only 128 invocations per workgroup: use up to 512, as many as the device has.
  uint32_t invocations = ctx.limits().max_workgroup_invocations;
  if (max_invocations) invocations = std::min(invocations, max_invocations);
  const uint32_t half = std::min<uint32_t>(kChunk / 2, std::bit_floor(std::max(invocations, 1u)));
  const uint32_t chunk = 2 * half, chunks = capacity / chunk;  // capacity >= 1024 is a multiple of any chunk
  struct LocalPush { uint32_t k, chunks; };
  struct GlobalPush { uint32_t k, j, half_n; };
  vk::Kernel& sort_chunks = ctx.kernel("sort_local", {0, half});
  vk::Kernel& merge_chunks = ctx.kernel("sort_local", {1, half});
  vk::Kernel& step = ctx.kernel("sort_global");
  seq.dispatch_groups(sort_chunks, {pairs}, LocalPush{0, chunks}, chunks, "sort");
  for (uint32_t k = 2 * chunk; k <= capacity && k != 0; k <<= 1) {
    for (uint32_t j = k / 2; j >= chunk; j >>= 1)
      seq.dispatch_items(step, {pairs}, GlobalPush{k, j, capacity / 2}, capacity / 2, "sort");
    seq.dispatch_groups(merge_chunks, {pairs}, LocalPush{k, chunks}, chunks, "sort");
  }
}

}  // namespace flow4d::ops
