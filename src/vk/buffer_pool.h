#pragma once
// Device buffers that Buffers gave back, kept for the next Buffer of the same or a slightly larger size
// class. Each sample's site sets, kernel maps and scratch come in nearly the same sizes as the previous
// sample's, and device allocation is slow on real drivers (the driver clears the memory), so a log's
// second frame should allocate next to nothing (docs/principles.md principle 6). Sizes round up to eighth-octave
// classes (at most 12.5% slack); a reused block may be up to two classes larger. Blocks not taken again between two trim() calls are freed, and the pool never holds more
// than its limit (oldest blocks go first). Contents of a reused block are whatever was left in it: ops
// must not expect zeroed memory (Vulkan never promised it).
#include <volk.h>

#include <cstdint>
#include <vector>

namespace flow4d::vk {

struct DeviceBlock {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  void* mapped = nullptr;
  uint64_t size_class = 0;  // the buffer's size, as created
  uint64_t counted = 0;     // device-memory bytes it holds (0 for host-visible staging)
  bool host_visible = false;
  uint64_t generation = 0;  // the trim generation in which it was given back
};

// Unmaps and frees a block's buffer and memory.
void destroy_block(VkDevice device, const DeviceBlock& block);

class BufferPool {
 public:
  explicit BufferPool(VkDevice device) : device_(device) {}
  ~BufferPool() { free_all(); }
  BufferPool(const BufferPool&) = delete;
  BufferPool& operator=(const BufferPool&) = delete;

  // The size a buffer for `bytes` is created with: >= bytes, a multiple of 4, at least 16.
  static uint64_t size_class(uint64_t bytes);

  // A held block of this memory kind and this class or up to 25% larger (at most 37.5% slack over the
  // bytes asked for), if there is one; `found` false otherwise.
  DeviceBlock take(uint64_t size_class, bool host_visible, bool& found);
  // Returns the device-memory bytes freed to stay under the limit (the caller keeps the count).
  uint64_t give(const DeviceBlock& block);
  // Frees the blocks not taken since the previous trim(); returns the device-memory bytes freed.
  uint64_t trim();
  uint64_t free_all();

  uint64_t held_bytes() const { return held_; }
  size_t held_blocks() const { return blocks_.size(); }
  void set_limit(uint64_t bytes) { limit_ = bytes; }

 private:
  uint64_t release(size_t i);  // frees blocks_[i]; returns its counted bytes

  VkDevice device_;
  std::vector<DeviceBlock> blocks_;  // in the order given back: oldest first
  uint64_t held_ = 0;                // bytes of every held block (counted or not)
  uint64_t limit_ = 1ull << 30;
  uint64_t generation_ = 0;
};

}  // namespace flow4d::vk
