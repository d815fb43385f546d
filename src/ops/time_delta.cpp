#include "ops/time_delta.h"

#include <algorithm>
#include <string>

#include "flow4d/error.h"
#include "ops/unique_runs.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

void time_delta(vk::Sequence& seq, vk::Buffer& keys, vk::Buffer& rows, uint32_t n, uint32_t channels, uint32_t frames,
                vk::Buffer& coefficients, const TimeDeltaOutput& out) {
  vk::Context& ctx = seq.context();
  if (frames < 2 || frames > 16) throw Error("time_delta: " + std::to_string(frames) + " frames (2 .. 16)");
  if (keys.size() < uint64_t(n) * 4 || rows.size() < uint64_t(n) * channels * 4 ||
      coefficients.size() < uint64_t(frames - 1) * 4 || out.keys->size() < uint64_t(n) * 4 ||
      out.features->size() < uint64_t(n) * channels * 4)
    throw Error("time_delta: a buffer smaller than its sites need");
  const uint64_t items = std::max(n, 1u);
  vk::Buffer& pairs = seq.scratch(items * 8);
  vk::Buffer& starts = seq.scratch((items + 1) * 4);
  vk::Buffer& item_run = seq.scratch(items * 4);
  struct Push {
    uint32_t n, frames;
  };
  seq.dispatch_items(ctx.kernel(shaders::delta_pairs), {keys, pairs}, Push{n, frames}, n, "delta");
  unique_runs(seq, pairs, n, {out.keys, &starts, &item_run, out.count});
  // One invocation per possible 3D site: those past the count (known on the device only) return at once.
  seq.dispatch_items(ctx.kernel(shaders::time_delta, {channels, frames}),
                     {keys, pairs, starts, rows, coefficients, *out.features, out.count}, n, "delta");
}

}  // namespace flow4d::ops
