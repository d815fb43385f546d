#include "ops/scan.h"

#include "flow4d/error.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
constexpr uint32_t kScanItems = 16;  // SCAN_ITEMS in shaders/common/scan_items.glsl
}  // namespace

// Reduce-then-scan: block totals (scan_reduce), their exclusive scan (this function again, on a list
// kScanItems * WG times shorter), then every block scanned from its offset (scan_blocks). The input is
// read twice and the output written once.
void exclusive_scan(vk::Sequence& seq, vk::BufferRange in, vk::BufferRange out, uint32_t n, vk::BufferRange total) {
  vk::Context& ctx = seq.context();
  if (total.offset % 4) throw Error("exclusive_scan: the total's offset is not a multiple of 4 bytes");
  if (n == 0) {
    seq.fill(*total.buffer, 0, 4, total.offset);
    return;
  }
  vk::Kernel& scan_blocks = ctx.kernel(shaders::scan_blocks);
  const uint32_t block = kScanItems * scan_blocks.local_size_x();  // values per workgroup
  const uint32_t blocks = uint32_t((uint64_t(n) + block - 1) / block);
  struct BlocksPush {
    uint32_t n, blocks, one_block, total_at;
  };
  const uint32_t total_at = uint32_t(total.offset / 4);
  if (blocks == 1) {  // `in` stands in for the offsets binding, which a single block does not read
    seq.dispatch_groups(scan_blocks, {in, out, in, *total.buffer}, BlocksPush{n, 1, 1, total_at}, 1, "scan");
    return;
  }
  vk::Buffer& sums = seq.scratch(uint64_t(blocks) * 4);
  vk::Buffer& offsets = seq.scratch(uint64_t(blocks) * 4);
  struct ReducePush {
    uint32_t n, blocks;
  };
  seq.dispatch_groups(ctx.kernel(shaders::scan_reduce), {in, sums}, ReducePush{n, blocks}, blocks, "scan");
  exclusive_scan(seq, sums, offsets, blocks, total);
  // The total came from the recursion: `sums` stands in for the total binding, which this pass does not
  // write (binding the caller's buffer would order later work on it after this pass for nothing).
  seq.dispatch_groups(scan_blocks, {in, out, offsets, sums}, BlocksPush{n, blocks, 0, 0}, blocks, "scan");
}

}  // namespace flow4d::ops
