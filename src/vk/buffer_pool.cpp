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
  // The smallest held block of this class or up to two classes larger (a sample's sizes drift a little
  // from the previous one's); among equals the most recently given back, likeliest warm in caches.
  const uint64_t largest = size_class <= 4096 ? size_class : size_class + size_class / 4;
  size_t best = blocks_.size();
  for (size_t i = blocks_.size(); i-- > 0;) {
    const DeviceBlock& b = blocks_[i];
    if (b.host_visible != host_visible || b.size_class < size_class || b.size_class > largest) continue;
    if (best == blocks_.size() || b.size_class < blocks_[best].size_class) best = i;
  }
  if (best == blocks_.size()) return {};
  DeviceBlock b = blocks_[best];
  blocks_.erase(blocks_.begin() + best);
  held_ -= b.size_class;
  found = true;
  return b;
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
  destroy_block(device_, b);
  return b.counted;
}

void destroy_block(VkDevice device, const DeviceBlock& b) {
  if (b.mapped) vkUnmapMemory(device, b.memory);
  vkDestroyBuffer(device, b.buffer, nullptr);
  vkFreeMemory(device, b.memory, nullptr);
}

}  // namespace flow4d::vk
