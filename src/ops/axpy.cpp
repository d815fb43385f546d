#include "ops/axpy.h"

#include "flow4d/error.h"
#include "vk/context.h"
#include "vk/kernel.h"
#include "vk/sequence.h"

namespace flow4d::ops {

void axpy(vk::Sequence& seq, vk::Buffer& x, vk::Buffer& y, uint64_t n, float a, float bias) {
  if (x.size() < n * 4 || y.size() < n * 4) throw Error("axpy: buffers hold fewer than n floats");
  vk::Context& ctx = seq.context();
  vk::Kernel& k = ctx.kernel(shaders::axpy, {64, vk::spec_float(bias)});
  struct Push {
    uint32_t n;
    float a;
  };
  for (const vk::ElementRange& r : vk::element_ranges(ctx, n, sizeof(float))) {
    seq.dispatch_items(k, {{x, r.first * 4, r.count * 4}, {y, r.first * 4, r.count * 4}},
                       Push{static_cast<uint32_t>(r.count), a}, r.count, "axpy");
  }
}

}  // namespace flow4d::ops
