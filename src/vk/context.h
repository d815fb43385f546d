#pragma once
// The Vulkan runtime's entry point (Kompute's "Manager"): instance, the chosen device and its compute queue,
// the validation messenger, the kernel cache and a staging area for uploads. Everything else in src/vk/
// (Buffer, Kernel, Sequence) is created from a Context and must be destroyed before it.
#include <volk.h>

#include <algorithm>
#include <atomic>
#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/runtime_options.h"
#include "flow4d/device.h"
#include "shaders/kernel_ids.h"
#include "vk/buffer_pool.h"

namespace flow4d::vk {

class Buffer;
class Kernel;
class PipelineCache;

struct ContextOptions {
  std::string device;          // selector as in select_device(); empty -> FLOW4D_DEVICE, then the best device
  bool validation = false;     // Khronos validation layer + messenger; also turned on by FLOW4D_VALIDATION=1
  bool force_staging = false;  // transfer through staging copies even where device memory is mappable
  uint32_t max_workgroup_invocations = 0;  // cap the device's limit (0: none), to test small devices' paths
  // Cap maxStorageBufferRange (0: none; also FLOW4D_MAX_STORAGE_RANGE=bytes), so the ops' ranged bindings,
  // which a real device needs only for frames of millions of points, run in tests at small sizes.
  uint64_t max_storage_buffer_range = 0;
  // Fill every new or reused buffer with 0xFF bytes (a NaN in every float), so an op that reads memory it
  // never wrote shows up in tests instead of passing on a driver that happens to hand out zeroes. Also
  // FLOW4D_POISON_BUFFERS=1.
  bool poison_buffers = false;
  // Pipeline cache file (vk/pipeline_cache.h): empty -> FLOW4D_PIPELINE_CACHE, then the default in
  // ~/.cache/flow4d; "off" keeps it in memory.
  std::string pipeline_cache;
  // The environment's switches, read at the API edge (core/runtime_options.h): the fallbacks of the fields
  // above, and the ops' and executors' knobs, which they read from the Context.
  core::RuntimeOptions runtime;
};

// The limits and capabilities ops consult instead of assuming a particular device.
struct DeviceLimits {
  uint32_t subgroup_size = 0;
  uint64_t max_shared_memory = 0;
  uint64_t max_storage_buffer_range = 0;
  uint64_t storage_offset_alignment = 0;
  uint64_t max_uniform_buffer_range = 0;  // a uniform block's binding (at least 16 KiB)
  uint64_t uniform_offset_alignment = 0;
  uint32_t max_workgroup_invocations = 0;
  uint32_t max_workgroup_count[3] = {0, 0, 0};
  bool timestamps = false;
  uint32_t timestamp_valid_bits = 0;
  double timestamp_period_ns = 0;
};

class Context {
 public:
  explicit Context(const ContextOptions& options = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const DeviceInfo& info() const { return info_; }
  const DeviceLimits& limits() const { return limits_; }
  bool validation_enabled() const { return validation_; }
  bool poisons_buffers() const { return poison_; }
  // The runtime switches the ops and executors read where they use them. Changing them between
  // recordings is for tests and measurements (FLOW4D_CONV_TERMS=passes against fused, say).
  const core::RuntimeOptions& runtime() const { return runtime_; }
  void set_runtime(const core::RuntimeOptions& runtime) { runtime_ = runtime; }
  // Validation-layer messages of severity warning or error since the Context was made.
  uint64_t validation_errors() const { return validation_errors_.load(); }
  uint64_t validation_warnings() const { return validation_warnings_.load(); }

  // A compute pipeline for an embedded shader, built once per (shader, specialization constants).
  // Specialization constant i gets spec[i] (raw 32-bit pattern; use spec_float() for floats).
  Kernel& kernel(shaders::ShaderId shader, const std::vector<uint32_t>& spec = {});
  // Pipelines built so far: a device that compiles at the first dispatch (lavapipe) pays for each.
  size_t kernels_built() const { return kernels_.size(); }
  PipelineCache& pipeline_cache() { return *pipeline_cache_; }

  // Records `record` into a one-time command buffer, submits it and waits.
  template <class F>
  void run_now(F&& record) {
    VkCommandBuffer cb = begin_one_time();
    record(cb);
    end_one_time(cb);
  }

  // Raw handles for the rest of src/vk/; ops never need these.
  VkDevice device() const { return device_; }
  VkPhysicalDevice physical_device() const { return physical_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  VkCommandPool command_pool() const { return command_pool_; }
  // Memory type for a buffer: device-local, mapped directly when the device shares memory with the host.
  uint32_t memory_type(uint32_t type_bits, bool host_visible) const;
  bool maps_device_memory() const { return map_device_memory_; }
  Buffer& staging(uint64_t min_bytes);  // reusable host-visible buffer for chunked transfers

  static void count_message(Context* self, bool error);

  // Freed Buffers' device memory is kept for the next Buffer of the same size class (vk/buffer_pool.h).
  // trim_buffer_pool() frees what was not reused since the previous call: call it once per unit of work
  // (the executor does, per sample), so a log's frames reuse each other's buffers.
  void trim_buffer_pool() { note_allocation(-int64_t(pool_->trim())); }
  void free_buffer_pool() { note_allocation(-int64_t(pool_->free_all())); }
  uint64_t pooled_bytes() const { return pool_->held_bytes(); }
  DeviceBlock take_block(uint64_t size_class, bool host_visible, bool& found) {
    return pool_->take(size_class, host_visible, found);
  }
  // A Buffer's end. Freeing a buffer that a Sequence recorded and has not run yet is a bug the pool would
  // otherwise hide (the memory could go to a new buffer before the commands run): it counts as a validation
  // error, and that block is kept aside until the Context ends.
  void give_block(const DeviceBlock& b);
  void note_recorded(VkBuffer b, int delta);  // Sequences: +1 when first recorded, -1 after run()

  // Device memory held now (by Buffers and the pool), and the most ever held at once (reset_peak() starts
  // a new watch).
  uint64_t memory_in_use() const { return memory_in_use_; }
  uint64_t memory_peak() const { return memory_peak_; }
  void reset_peak() { memory_peak_ = memory_in_use_; }
  uint64_t allocations() const { return allocations_; }  // device allocations made so far (the pool's reuses are not)
  // Commands recorded and host waits made on this Context so far, for per-sample counts in profiles.
  struct WorkCounts {
    uint64_t dispatches = 0, barriers = 0, transfers = 0, host_waits = 0;  // transfers: fills and copies
  };
  const WorkCounts& work() const { return work_; }
  WorkCounts& count_work() { return work_; }
  void note_allocation(int64_t bytes) {
    if (bytes > 0) ++allocations_;
    memory_in_use_ += uint64_t(bytes);
    memory_peak_ = std::max(memory_peak_, memory_in_use_);
  }

 private:
  VkCommandBuffer begin_one_time();
  void end_one_time(VkCommandBuffer cb);

  DeviceInfo info_;
  DeviceLimits limits_;
  bool validation_ = false;
  bool poison_ = false;
  core::RuntimeOptions runtime_;
  bool map_device_memory_ = false;
  std::atomic<uint64_t> validation_errors_{0}, validation_warnings_{0};
  uint64_t memory_in_use_ = 0, memory_peak_ = 0, allocations_ = 0;
  WorkCounts work_;

  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  PFN_vkDestroyDebugUtilsMessengerEXT destroy_messenger_ = nullptr;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  VkCommandPool command_pool_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkPhysicalDeviceMemoryProperties memory_{};

  std::unique_ptr<PipelineCache> pipeline_cache_;  // outlives the kernels; saved when the Context ends
  std::map<std::pair<std::string, std::vector<uint32_t>>, std::unique_ptr<Kernel>> kernels_;
  std::unique_ptr<Buffer> staging_;
  std::unique_ptr<BufferPool> pool_;            // made with the device; emptied after every Buffer the Context owns
  std::unordered_map<VkBuffer, int> recorded_;  // buffers in Sequences not yet run, with their counts
  std::vector<DeviceBlock> freed_while_recorded_;
};

inline uint32_t spec_float(float f) {
  uint32_t u;
  static_assert(sizeof u == sizeof f);
  __builtin_memcpy(&u, &f, sizeof u);
  return u;
}

}  // namespace flow4d::vk
