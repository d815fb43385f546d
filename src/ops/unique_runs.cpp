#include "ops/unique_runs.h"

#include "flow4d/error.h"
#include "ops/scan.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

void unique_runs(vk::Sequence& seq, vk::Buffer& pairs, uint32_t n_items, const UniqueRuns& out) {
  vk::Context& ctx = seq.context();
  if (pairs.size() < uint64_t(n_items) * 8) throw Error("unique_runs: fewer pairs than items");
  if (n_items == 0) {  // no runs: the count and starts[0] are 0
    seq.fill(*out.starts, 0, 4);
    seq.fill(*out.count.buffer, 0, 4, out.count.offset);
    return;
  }
  vk::Buffer& heads = seq.scratch(uint64_t(n_items) * 4);
  vk::Buffer& prefix = seq.scratch(uint64_t(n_items) * 4);
  seq.fill(*out.item_run, 0xFFFFFFFFu, uint64_t(n_items) * 4);
  seq.fill(*out.starts, 0, 4);  // an empty set still has starts[0] = 0
  struct Push {
    uint32_t n;
  };
  seq.dispatch_items(ctx.kernel(shaders::unique_heads), {pairs, heads}, Push{n_items}, n_items, "unique");
  exclusive_scan(seq, heads, prefix, n_items, out.count);
  seq.dispatch_items(ctx.kernel(shaders::unique_scatter), {pairs, heads, prefix, *out.keys, *out.starts, *out.item_run},
                     Push{n_items}, n_items, "unique");
}

}  // namespace flow4d::ops
