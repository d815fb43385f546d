#include "vk/context.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>

#include "vk/buffer.h"
#include "vk/check.h"
#include "vk/instance.h"
#include "vk/kernel.h"
#include "vk/pipeline_cache.h"

namespace flow4d::vk {

namespace {

VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                          VkDebugUtilsMessageTypeFlagsEXT type,
                                          const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  const bool error = severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  const char* kind = (type & VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT) ? "validation" : "vulkan";
  std::fprintf(stderr, "flow4d: %s %s: %s\n", kind, error ? "error" : "warning", data->pMessage);
  // Loader chatter (general messages) is shown but not counted: only the validation layer's verdicts are.
  if (type & (VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT))
    Context::count_message(static_cast<Context*>(user), error);
  return VK_FALSE;
}

// ContextOptions::max_storage_buffer_range, else FLOW4D_MAX_STORAGE_RANGE; 0 for none.
uint64_t storage_range_cap(const ContextOptions& options) {
  if (options.max_storage_buffer_range) return options.max_storage_buffer_range;
  const std::string& v = options.runtime.max_storage_range;
  if (v.empty()) return 0;
  char* end = nullptr;
  const unsigned long long bytes = std::strtoull(v.c_str(), &end, 10);
  if (*end || bytes < 256) throw Error("FLOW4D_MAX_STORAGE_RANGE='" + v + "': give a byte count >= 256");
  return bytes;
}

}  // namespace

void Context::count_message(Context* self, bool error) {
  (error ? self->validation_errors_ : self->validation_warnings_).fetch_add(1);
}

Context::Context(const ContextOptions& options) {
  runtime_ = options.runtime;
  validation_ = options.validation || runtime_.validation;
  poison_ = options.poison_buffers || runtime_.poison_buffers;
  Instance instance = create_instance({validation_, &on_message, this});
  instance_ = instance.handle;
  messenger_ = instance.messenger;
  destroy_messenger_ = instance.destroy_messenger;
  try {
    auto physical = physical_devices(instance_);
    std::vector<DeviceInfo> infos;
    for (uint32_t i = 0; i < physical.size(); ++i) infos.push_back(describe_device(physical[i], i));
    const std::string selector = options.device.empty() ? runtime_.device : options.device;
    info_ = select_device(infos, selector);
    physical_ = physical[info_.index];
    queue_family_ = compute_queue_family(physical_);

    VkPhysicalDeviceProperties props;
    vkGetPhysicalDeviceProperties(physical_, &props);
    uint32_t nfam = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nfam, nullptr);
    std::vector<VkQueueFamilyProperties> families(nfam);
    vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nfam, families.data());
    limits_.subgroup_size = info_.subgroup_size;
    limits_.max_shared_memory = info_.max_shared_memory;
    limits_.max_storage_buffer_range = info_.max_storage_buffer_range;
    if (const uint64_t cap = storage_range_cap(options); cap)
      limits_.max_storage_buffer_range = std::min(limits_.max_storage_buffer_range, cap);
    limits_.storage_offset_alignment = std::max<uint64_t>(info_.min_storage_buffer_offset_alignment, 4);
    limits_.max_uniform_buffer_range = props.limits.maxUniformBufferRange;
    limits_.uniform_offset_alignment = std::max<uint64_t>(props.limits.minUniformBufferOffsetAlignment, 4);
    limits_.max_workgroup_invocations = info_.max_workgroup_invocations;
    if (options.max_workgroup_invocations)
      limits_.max_workgroup_invocations =
          std::min(limits_.max_workgroup_invocations, options.max_workgroup_invocations);
    for (int i = 0; i < 3; ++i) limits_.max_workgroup_count[i] = info_.max_workgroup_count[i];
    limits_.timestamps = info_.timestamps;
    limits_.timestamp_valid_bits = families[queue_family_].timestampValidBits;
    limits_.timestamp_period_ns = props.limits.timestampPeriod;
    vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);
    // Mapping device memory directly pays off where it is the host's own memory; a discrete GPU's
    // host-visible VRAM (resizable BAR) is slow to read back, so those go through staging copies.
    map_device_memory_ = info_.host_visible_device_memory && info_.type_rank != 4 && !options.force_staging;

    // Enable the optional features the device has; shaders that need one check DeviceInfo first.
    VkPhysicalDeviceVulkan12Features f12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    f12.shaderFloat16 = info_.shader_float16;
    f12.shaderBufferInt64Atomics = info_.buffer_int64_atomics;
    VkPhysicalDeviceVulkan11Features f11{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES};
    f11.pNext = &f12;
    f11.storageBuffer16BitAccess = info_.storage_buffer_16bit;
    VkPhysicalDeviceFeatures2 features{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    features.pNext = &f11;
    features.features.shaderInt64 = info_.shader_int64;

    const float priority = 1.0f;
    VkDeviceQueueCreateInfo queue_info{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    queue_info.queueFamilyIndex = queue_family_;
    queue_info.queueCount = 1;
    queue_info.pQueuePriorities = &priority;
    VkDeviceCreateInfo device_info{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    device_info.pNext = &features;
    device_info.queueCreateInfoCount = 1;
    device_info.pQueueCreateInfos = &queue_info;
    FLOW4D_VK(vkCreateDevice(physical_, &device_info, nullptr, &device_));
    // Device functions stay the loader's trampolines (no volkLoadDevice), so several Contexts on
    // different devices can live in one process.
    vkGetDeviceQueue(device_, queue_family_, 0, &queue_);
    pool_ = std::make_unique<BufferPool>(device_);
    // Freed buffers kept for reuse: up to a quarter of device memory, at most 1 GiB.
    if (info_.device_local_bytes > 0) pool_->set_limit(std::min<uint64_t>(1ull << 30, info_.device_local_bytes / 4));

    VkCommandPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool_info.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pool_info.queueFamilyIndex = queue_family_;
    FLOW4D_VK(vkCreateCommandPool(device_, &pool_info, nullptr, &command_pool_));
    VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    FLOW4D_VK(vkCreateFence(device_, &fence_info, nullptr, &fence_));
    pipeline_cache_ = std::make_unique<PipelineCache>(
        device_, props,
        pipeline_cache_path(options.pipeline_cache.empty() ? runtime_.pipeline_cache : options.pipeline_cache, props,
                            runtime_));
  } catch (...) {
    if (fence_) vkDestroyFence(device_, fence_, nullptr);
    if (command_pool_) vkDestroyCommandPool(device_, command_pool_, nullptr);
    if (device_) vkDestroyDevice(device_, nullptr);
    destroy_instance(instance);
    throw;
  }
}

Context::~Context() {
  if (device_) vkDeviceWaitIdle(device_);
  kernels_.clear();
  pipeline_cache_.reset();
  staging_.reset();
  pool_.reset();
  for (const DeviceBlock& b : freed_while_recorded_) destroy_block(device_, b);
  if (fence_) vkDestroyFence(device_, fence_, nullptr);
  if (command_pool_) vkDestroyCommandPool(device_, command_pool_, nullptr);
  if (device_) vkDestroyDevice(device_, nullptr);
  Instance instance{instance_, messenger_, destroy_messenger_};
  destroy_instance(instance);
}

void Context::give_block(const DeviceBlock& b) {
  if (recorded_.count(b.buffer)) {
    // While an exception unwinds, the Sequence that recorded the buffer is abandoned with it and never
    // runs: keep the block until then, but this is no bug to report.
    if (std::uncaught_exceptions() == 0) {
      std::fprintf(stderr, "flow4d: internal error: a buffer was freed while a Sequence that uses it has not run\n");
      count_message(this, true);
    }
    freed_while_recorded_.push_back(b);
    return;
  }
  note_allocation(-int64_t(pool_->give(b)));
}

void Context::note_recorded(VkBuffer b, int delta) {
  int& n = recorded_[b];
  n += delta;
  if (n <= 0) recorded_.erase(b);
}

Kernel& Context::kernel(shaders::ShaderId shader, const std::vector<uint32_t>& spec) {
  auto key = std::make_pair(std::string(shader.name), spec);
  auto it = kernels_.find(key);
  if (it == kernels_.end()) it = kernels_.emplace(key, std::make_unique<Kernel>(*this, shader.name, spec)).first;
  return *it->second;
}

uint32_t Context::memory_type(uint32_t type_bits, bool host_visible) const {
  const VkMemoryPropertyFlags mappable = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  std::vector<VkMemoryPropertyFlags> wishes;
  if (host_visible) {
    wishes = {mappable | VK_MEMORY_PROPERTY_HOST_CACHED_BIT, mappable};
  } else if (map_device_memory_) {
    wishes = {VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | mappable};
  } else {
    wishes = {VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT};
  }
  for (VkMemoryPropertyFlags want : wishes)
    for (uint32_t t = 0; t < memory_.memoryTypeCount; ++t)
      if ((type_bits & (1u << t)) && (memory_.memoryTypes[t].propertyFlags & want) == want) return t;
  throw Error("device " + info_.name + " has no suitable memory type for a storage buffer");
}

Buffer& Context::staging(uint64_t min_bytes) {
  if (!staging_ || staging_->size() < min_bytes) {
    staging_.reset();
    staging_ = std::make_unique<Buffer>(*this, min_bytes, /*host_visible=*/true);
  }
  return *staging_;
}

VkCommandBuffer Context::begin_one_time() {
  VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  alloc.commandPool = command_pool_;
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  VkCommandBuffer cb;
  FLOW4D_VK(vkAllocateCommandBuffers(device_, &alloc, &cb));
  VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  FLOW4D_VK(vkBeginCommandBuffer(cb, &begin));
  return cb;
}

void Context::end_one_time(VkCommandBuffer cb) {
  // Make the transfer visible to later submissions and to the host.
  VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  barrier.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_UNIFORM_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT |
                          VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(
      cb, VK_PIPELINE_STAGE_TRANSFER_BIT,
      VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT, 0, 1,
      &barrier, 0, nullptr, 0, nullptr);
  FLOW4D_VK(vkEndCommandBuffer(cb));
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &cb;
  VkResult r = vkQueueSubmit(queue_, 1, &submit, fence_);
  if (r == VK_SUCCESS) r = vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX);
  ++work_.host_waits;
  ++work_.transfers;
  vkResetFences(device_, 1, &fence_);
  vkFreeCommandBuffers(device_, command_pool_, 1, &cb);
  check(r, "vkQueueSubmit/vkWaitForFences (transfer)");
}

}  // namespace flow4d::vk
