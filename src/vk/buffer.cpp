#include "vk/buffer.h"

#include <algorithm>
#include <cstring>
#include <numeric>
#include <string>

#include "vk/check.h"
#include "vk/context.h"

namespace flow4d::vk {

namespace {
constexpr uint64_t kStagingChunk = 32ull << 20;  // bounded staging memory whatever the transfer size

std::string mib(uint64_t bytes) { return std::to_string((bytes + (1 << 20) - 1) >> 20) + " MiB"; }
}  // namespace

Buffer::Buffer(Context& ctx, uint64_t bytes, bool host_visible) : ctx_(ctx), size_(bytes) {
  const uint64_t size_class = BufferPool::size_class(bytes);  // Vulkan has no zero-sized buffers
  bool reused = false;
  block_ = ctx.take_block(size_class, host_visible, reused);
  if (!reused) block_ = allocate(ctx, size_class, host_visible, bytes);
  if (ctx.poisons_buffers()) {
    if (block_.mapped) {
      std::memset(block_.mapped, 0xFF, block_.size_class);
    } else {
      ctx.run_now([&](VkCommandBuffer cb) { vkCmdFillBuffer(cb, block_.buffer, 0, VK_WHOLE_SIZE, 0xFFFFFFFFu); });
    }
  }
}

DeviceBlock Buffer::allocate(Context& ctx, uint64_t size_class, bool host_visible, uint64_t asked) {
  DeviceBlock b;
  b.size_class = size_class;
  b.host_visible = host_visible;
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = size_class;
  // Any buffer may be bound as a uniform block too (small weights every invocation reads).
  info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT |
               VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VkResult r = vkCreateBuffer(ctx.device(), &info, nullptr, &b.buffer);
  if (r != VK_SUCCESS)
    throw Error("cannot create a buffer of " + mib(asked) + " on " + ctx.info().name + ": " + result_name(r));

  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(ctx.device(), b.buffer, &req);
  VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  alloc.allocationSize = req.size;
  try {
    alloc.memoryTypeIndex = ctx.memory_type(req.memoryTypeBits, host_visible);
  } catch (...) {
    vkDestroyBuffer(ctx.device(), b.buffer, nullptr);
    throw;
  }
  r = vkAllocateMemory(ctx.device(), &alloc, nullptr, &b.memory);
  if (r != VK_SUCCESS) {
    vkDestroyBuffer(ctx.device(), b.buffer, nullptr);
    throw Error("out of device memory: cannot allocate " + mib(asked) + " on " + ctx.info().name + " (" +
                result_name(r) + ")");
  }
  FLOW4D_VK(vkBindBufferMemory(ctx.device(), b.buffer, b.memory, 0));
  if (!host_visible) {  // staging buffers are host memory, not counted
    b.counted = req.size;
    ctx.note_allocation(int64_t(b.counted));
  }
  if (host_visible || ctx.maps_device_memory())
    FLOW4D_VK(vkMapMemory(ctx.device(), b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped));
  return b;
}

// The memory stays held (and counted) in the pool until the pool frees it.
Buffer::~Buffer() { ctx_.give_block(block_); }

void Buffer::check_range(uint64_t bytes, uint64_t offset, const char* what) const {
  if (offset > size_ || bytes > size_ - offset)
    throw Error(std::string(what) + " of " + std::to_string(bytes) + " bytes at offset " + std::to_string(offset) +
                " runs past the end of a " + std::to_string(size_) + "-byte buffer");
}

void Buffer::upload(const void* src, uint64_t bytes, uint64_t offset) {
  check_range(bytes, offset, "upload");
  if (bytes == 0) return;
  if (block_.mapped) {
    std::memcpy(static_cast<char*>(block_.mapped) + offset, src, bytes);
    return;
  }
  Buffer& staging = ctx_.staging(std::min(bytes, kStagingChunk));
  for (uint64_t done = 0; done < bytes;) {
    const uint64_t n = std::min(bytes - done, staging.size());
    std::memcpy(staging.data(), static_cast<const char*>(src) + done, n);
    ctx_.run_now([&](VkCommandBuffer cb) {
      VkBufferCopy region{0, offset + done, n};
      vkCmdCopyBuffer(cb, staging.handle(), block_.buffer, 1, &region);
    });
    done += n;
  }
}

void Buffer::download(void* dst, uint64_t bytes, uint64_t offset) const {
  check_range(bytes, offset, "download");
  if (bytes == 0) return;
  if (block_.mapped) {
    std::memcpy(dst, static_cast<const char*>(block_.mapped) + offset, bytes);
    return;
  }
  Buffer& staging = ctx_.staging(std::min(bytes, kStagingChunk));
  for (uint64_t done = 0; done < bytes;) {
    const uint64_t n = std::min(bytes - done, staging.size());
    ctx_.run_now([&](VkCommandBuffer cb) {
      VkBufferCopy region{offset + done, 0, n};
      vkCmdCopyBuffer(cb, block_.buffer, staging.handle(), 1, &region);
    });
    std::memcpy(static_cast<char*>(dst) + done, staging.data(), n);
    done += n;
  }
}

std::vector<ElementRange> element_ranges(const Context& ctx, uint64_t count, uint64_t element_bytes) {
  return row_ranges(ctx, count, {element_bytes});
}

std::vector<ElementRange> row_ranges(const Context& ctx, uint64_t rows, std::initializer_list<uint64_t> row_bytes) {
  const uint64_t align = ctx.limits().storage_offset_alignment;
  uint64_t widest = 1, step = 1;  // step: the fewest rows that keep every binding's offset aligned
  for (uint64_t b : row_bytes) {
    if (b == 0) throw Error("row_ranges: a binding with 0 bytes per row");
    widest = std::max(widest, b);
    step = std::lcm(step, align / std::gcd(align, b));
  }
  uint64_t per_run = std::min<uint64_t>(ctx.limits().max_storage_buffer_range / widest, 1ull << 30);
  if (per_run >= step)
    per_run -= per_run % step;
  else if (rows > per_run)
    per_run = 0;  // a second run would start misaligned
  if (per_run == 0)
    throw Error("a row of " + std::to_string(widest) +
                " bytes cannot be bound in aligned runs within this device's "
                "maxStorageBufferRange (" +
                std::to_string(ctx.limits().max_storage_buffer_range) + " bytes)");
  std::vector<ElementRange> out;
  for (uint64_t first = 0; first < rows; first += per_run) out.push_back({first, std::min(per_run, rows - first)});
  return out;
}

std::vector<ElementRange> read_windows(const Context& ctx, const Buffer& buffer, uint64_t row_bytes) {
  const uint64_t rows = buffer.size() / row_bytes;
  if (buffer.size() <= ctx.limits().max_storage_buffer_range) return {{0, rows}};
  return row_ranges(ctx, rows, {row_bytes});
}

uint64_t BufferRange::size() const { return bytes == VK_WHOLE_SIZE ? buffer->size() - offset : bytes; }

}  // namespace flow4d::vk
