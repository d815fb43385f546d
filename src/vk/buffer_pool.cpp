#include "vk/buffer_pool.h"

#include <algorithm>
#include <bit>

namespace flow4d::vk {

uint64_t BufferPool::size_class(uint64_t bytes) {
  const uint64_t b = std::max<uint64_t>(16, (bytes + 3) & ~uint64_t(3));
  if (b <= 4096) return (b + 255) & ~uint64_t(255);
  const uint64_t step = std::bit_floor(b) >> 3;  // eight classes per octave
  return (b + step - 1) / step * step;
}

DeviceBlock BufferPool::take(uint64_t size_class, bool host_visible, bool& found) {
  found = false;
  // The most recently given back first: its memory is the likeliest to be warm in caches.
  for (size_t i = blocks_.size(); i-- > 0;) {
    if (blocks_[i].size_class != size_class || blocks_[i].host_visible != host_visible) continue;
    DeviceBlock b = blocks_[i];
    blocks_.erase(blocks_.begin() + i);
    held_ -= b.size_class;
    found = true;
    return b;
  }
  return {};
}

uint64_t BufferPool::give(const DeviceBlock& block) {
  DeviceBlock b = block;
  b.generation = generation_;
  blocks_.push_back(b);
  held_ += b.size_class;
  uint64_t freed = 0;
  while (held_ > limit_ && !blocks_.empty()) freed += release(0);
  return freed;
}

uint64_t BufferPool::trim() {
  uint64_t freed = 0;
  for (size_t i = blocks_.size(); i-- > 0;)
    if (blocks_[i].generation < generation_) freed += release(i);
  ++generation_;
  return freed;
}

uint64_t BufferPool::free_all() {
  uint64_t freed = 0;
  while (!blocks_.empty()) freed += release(blocks_.size() - 1);
  return freed;
}

uint64_t BufferPool::release(size_t i) {
  const DeviceBlock b = blocks_[i];
  blocks_.erase(blocks_.begin() + i);
  held_ -= b.size_class;
  if (b.mapped) vkUnmapMemory(device_, b.memory);
  vkDestroyBuffer(device_, b.buffer, nullptr);
  vkFreeMemory(device_, b.memory, nullptr);
  return b.counted;
}

}  // namespace flow4d::vk
