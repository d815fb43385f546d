#pragma once
// Loader start-up, instance creation and the description of physical devices (shared by list_devices()
// and Context, so `flow4d devices` reports exactly what a Context would see).
#include <volk.h>

#include <vector>

#include "flow4d/device.h"

namespace flow4d::vk {

// Loads libvulkan through volk once; throws flow4d::Error with install advice when there is no loader.
void load_vulkan();

struct InstanceRequest {
  bool validation = false;
  PFN_vkDebugUtilsMessengerCallbackEXT callback = nullptr;  // with validation only
  void* user_data = nullptr;
};

struct Instance {
  VkInstance handle = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger = VK_NULL_HANDLE;
  // Kept per instance: volk's global pointer is reloaded by every new instance, and one made without
  // debug utils (list_devices) would leave it null for a Context that needs it at destruction.
  PFN_vkDestroyDebugUtilsMessengerEXT destroy_messenger = nullptr;
};

Instance create_instance(const InstanceRequest& request);
void destroy_instance(Instance& instance);

// Physical devices of `instance`, in loader order. Throws when there are none.
std::vector<VkPhysicalDevice> physical_devices(VkInstance instance);
DeviceInfo describe_device(VkPhysicalDevice device, uint32_t index);
// The compute queue family the engine uses on `device`, or UINT32_MAX when it has none.
uint32_t compute_queue_family(VkPhysicalDevice device);

}  // namespace flow4d::vk
