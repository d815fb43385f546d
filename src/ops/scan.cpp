#include "ops/scan.h"

#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

void exclusive_scan(vk::Sequence& seq, vk::BufferRange in, vk::BufferRange out, uint32_t n, vk::BufferRange total) {
  vk::Context& ctx = seq.context();
  if (n == 0) {
    seq.fill(*total.buffer, 0, 4, total.offset);
    return;
  }
  vk::Kernel& scan_blocks = ctx.kernel("scan_blocks");
  const uint32_t block = 4 * scan_blocks.local_size_x();  // values per workgroup
  const uint32_t blocks = (n + block - 1) / block;
  vk::Buffer& sums = seq.scratch(uint64_t(blocks) * 4);
  struct BlocksPush { uint32_t n, blocks; };
  seq.dispatch_groups(scan_blocks, {in, out, sums}, BlocksPush{n, blocks}, blocks, "scan");
  if (blocks == 1) {
    seq.copy(sums, *total.buffer, 4, 0, total.offset);
    return;
  }
  vk::Buffer& offsets = seq.scratch(uint64_t(blocks) * 4);
  exclusive_scan(seq, sums, offsets, blocks, total);
  struct AddPush { uint32_t n, block; };
  seq.dispatch_items(ctx.kernel("scan_add"), {out, offsets}, AddPush{n, block}, n, "scan");
}

}  // namespace flow4d::ops
