#include "ops/tail_fill.h"

#include "flow4d/error.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
void record(vk::Sequence& seq, vk::Buffer& counts, uint32_t count_index, vk::Buffer& target, uint32_t size,
            uint32_t value, bool repeat) {
  if (counts.size() < (uint64_t(count_index) + 1) * 4)
    throw Error("fill_tail: no count at index " + std::to_string(count_index));
  if (target.size() < uint64_t(size) * 4) throw Error("fill_tail: the buffer is smaller than its size");
  if (size == 0) return;
  struct Push {
    uint32_t size, count_index, value;
  };
  seq.dispatch_items(seq.context().kernel(shaders::fill_tail, {repeat ? 1u : 0u}), {counts, target},
                     Push{size, count_index, value}, size, "fill tail");
}
}  // namespace

void fill_tail(vk::Sequence& seq, vk::Buffer& counts, uint32_t count_index, vk::Buffer& target, uint32_t size,
               uint32_t value) {
  record(seq, counts, count_index, target, size, value, false);
}

void repeat_tail(vk::Sequence& seq, vk::Buffer& counts, uint32_t count_index, vk::Buffer& target, uint32_t size) {
  record(seq, counts, count_index, target, size, 0, true);
}

}  // namespace flow4d::ops
