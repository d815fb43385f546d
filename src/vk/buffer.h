#pragma once
// A storage buffer on the device (Kompute's "Tensor", untyped). Device-local memory; on devices that share
// memory with the host (lavapipe, integrated GPUs) it is mapped and read/written directly, elsewhere
// transfers go through the Context's staging buffer in chunks.
#include <volk.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <initializer_list>
#include <vector>

#include "vk/buffer_pool.h"

namespace flow4d::vk {

class Context;

class Buffer {
 public:
  // `bytes` may be 0: such a buffer binds (Vulkan has no empty buffers, so a few bytes are allocated) and
  // transfers nothing. `host_visible` forces mappable memory (staging). The contents start undefined:
  // the memory may be a freed buffer's, reused (vk/buffer_pool.h).
  Buffer(Context& ctx, uint64_t bytes, bool host_visible = false);
  ~Buffer();
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  uint64_t size() const { return size_; }
  VkBuffer handle() const { return block_.buffer; }
  bool mapped() const { return block_.mapped != nullptr; }
  void* data() { return block_.mapped; }

  // Synchronous transfers at a byte offset; they wait for the device, so call them outside a Sequence.
  void upload(const void* src, uint64_t bytes, uint64_t offset = 0);
  void download(void* dst, uint64_t bytes, uint64_t offset = 0) const;

  template <class T>
  void upload(std::span<const T> src, uint64_t offset = 0) {
    upload(src.data(), src.size_bytes(), offset);
  }
  template <class T>
  void upload(const std::vector<T>& src, uint64_t offset = 0) {
    upload(src.data(), src.size() * sizeof(T), offset);
  }
  template <class T>
  std::vector<T> download_as(size_t count, uint64_t offset = 0) const {
    std::vector<T> out(count);
    download(out.data(), count * sizeof(T), offset);
    return out;
  }

 private:
  void check_range(uint64_t bytes, uint64_t offset, const char* what) const;
  static DeviceBlock allocate(Context& ctx, uint64_t size_class, bool host_visible, uint64_t asked);

  Context& ctx_;
  uint64_t size_ = 0;  // what was asked for; the block behind it may be a little larger
  DeviceBlock block_;  // from the Context's pool or newly allocated; given back to the pool at the end
};

// A sub-range of a buffer bound to one shader binding. A whole-buffer range is implicit from a Buffer&.
struct BufferRange {
  Buffer* buffer = nullptr;
  uint64_t offset = 0;
  uint64_t bytes = VK_WHOLE_SIZE;         // to the end of the buffer
  BufferRange(Buffer& b) : buffer(&b) {}  // NOLINT: implicit on purpose, bindings read as {a, b, c}
  BufferRange(Buffer& b, uint64_t off, uint64_t n) : buffer(&b), offset(off), bytes(n) {}
  uint64_t size() const;
};

// Splits `count` elements of `element_bytes` each into runs that can be bound one at a time: each run's
// bytes fit maxStorageBufferRange and its byte offset meets minStorageBufferOffsetAlignment. Ops bind
// buffers larger than the device's binding limit this way. No runs for count 0.
struct ElementRange {
  uint64_t first = 0, count = 0;
};
std::vector<ElementRange> element_ranges(const Context& ctx, uint64_t count, uint64_t element_bytes);

// The same for an op whose bindings are indexed by one row number, each with its own bytes per row: every
// run's rows fit maxStorageBufferRange in the widest binding and start at an aligned offset in all of
// them. A shader that only indexes those bindings by row runs unchanged on each run (push n = run.count).
std::vector<ElementRange> row_ranges(const Context& ctx, uint64_t rows, std::initializer_list<uint64_t> row_bytes);
// Windows of rows of `buffer` (row_bytes each) for an op that reads rows at random (a gather): one window
// covering every row when the whole buffer fits one binding (bind it whole then), otherwise aligned runs
// that each fit, one pass per window.
std::vector<ElementRange> read_windows(const Context& ctx, const Buffer& buffer, uint64_t row_bytes);
// A binding's share of one run: bytes [first * row_bytes, (first + count) * row_bytes).
inline BufferRange rows_of(Buffer& b, const ElementRange& run, uint64_t row_bytes) {
  return {b, run.first * row_bytes, run.count * row_bytes};
}

}  // namespace flow4d::vk
