#include "ops/scan.h"

#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
constexpr uint32_t kBlock = 1024;  // values per workgroup in scan_blocks.comp
}

void exclusive_scan(vk::Sequence& seq, vk::BufferRange in, vk::BufferRange out, uint32_t n, vk::BufferRange total) {
  vk::Context& ctx = seq.context();
  if (n == 0) {
    seq.fill(*total.buffer, 0, 4, total.offset);
    return;
  }
  const uint32_t blocks = (n + kBlock - 1) / kBlock;
  vk::Buffer& sums = seq.scratch(uint64_t(blocks) * 4);
  struct BlocksPush { uint32_t n, blocks; };
  seq.dispatch_groups(ctx.kernel("scan_blocks"), {in, out, sums}, BlocksPush{n, blocks}, blocks, "scan");
  if (blocks == 1) {
    seq.copy(sums, *total.buffer, 4, 0, total.offset);
    return;
  }
  vk::Buffer& offsets = seq.scratch(uint64_t(blocks) * 4);
  exclusive_scan(seq, sums, offsets, blocks, total);
  struct AddPush { uint32_t n; };
  seq.dispatch_items(ctx.kernel("scan_add"), {out, offsets}, AddPush{n}, n, "scan");
}

}  // namespace flow4d::ops
