#include "vk/instance.h"

#ifdef FLOW4D_KEEP_VULKAN_LIBRARIES
#include <dlfcn.h>
#endif

#include <algorithm>
#include <cctype>
#include <cstring>
#include <mutex>
#include <string>

#include "vk/check.h"

namespace flow4d::vk {

namespace {

const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";
const char* kNoDriverAdvice =
    "install a Vulkan driver (Debian: mesa-vulkan-drivers provides the software device lavapipe; GPUs need "
    "their vendor's driver), and check that VK_DRIVER_FILES / VK_ICD_FILENAMES, if set, name existing ICD "
    "files (lavapipe: /usr/share/vulkan/icd.d/lvp_icd.x86_64.json)";

std::string version_string(uint32_t v) {
  return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
         std::to_string(VK_API_VERSION_PATCH(v));
}

// Vendors pack driverVersion differently; these are the conventions vulkan.gpuinfo.org decodes.
std::string driver_version_string(uint32_t vendor, uint32_t v) {
  if (vendor == 0x10DE) {  // NVIDIA: 10.8.8.6
    return std::to_string(v >> 22) + "." + std::to_string((v >> 14) & 0xff) + "." + std::to_string((v >> 6) & 0xff) +
           "." + std::to_string(v & 0x3f);
  }
  return version_string(v);
}

const char* type_name(VkPhysicalDeviceType t, int* rank) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
      *rank = 4;
      return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
      *rank = 3;
      return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      *rank = 2;
      return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      *rank = 1;
      return "CPU";
    default:
      *rank = 0;
      return "other";
  }
}

bool has_layer(const char* name) {
  uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  return std::any_of(layers.begin(), layers.end(),
                     [&](const VkLayerProperties& l) { return std::strcmp(l.layerName, name) == 0; });
}

bool has_instance_extension(const char* name, const char* layer = nullptr) {
  uint32_t n = 0;
  vkEnumerateInstanceExtensionProperties(layer, &n, nullptr);
  std::vector<VkExtensionProperties> ext(n);
  vkEnumerateInstanceExtensionProperties(layer, &n, ext.data());
  return std::any_of(ext.begin(), ext.end(),
                     [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

}  // namespace

#ifdef FLOW4D_KEEP_VULKAN_LIBRARIES
// Sanitizer builds only: the loader unloads drivers and layers when an instance is destroyed, after which
// LeakSanitizer reports their allocations at exit as "<unknown module>" and no suppression can name them.
// Opening them once more with RTLD_NODELETE keeps them mapped, so third-party leaks are attributed to
// their libraries (tests/sanitizers/lsan.supp). A library that is not installed is skipped.
static void keep_vulkan_libraries() {
  for (const char* lib : {"libvulkan.so.1", "libvulkan_lvp.so", "libVkLayer_khronos_validation.so"})
    dlopen(lib, RTLD_NOW | RTLD_NODELETE);
}
#endif

void load_vulkan() {
  static std::once_flag once;
  static VkResult result = VK_SUCCESS;
  std::call_once(once, [] {
#ifdef FLOW4D_KEEP_VULKAN_LIBRARIES
    keep_vulkan_libraries();
#endif
    result = volkInitialize();
  });
  if (result != VK_SUCCESS) {
    throw Error(
        "no Vulkan loader found (libvulkan.so.1 could not be opened): install libvulkan1 (Debian: apt-get "
        "install libvulkan1 mesa-vulkan-drivers)");
  }
}

Instance create_instance(const InstanceRequest& request) {
  load_vulkan();
  if (volkGetInstanceVersion() < VK_API_VERSION_1_2) {
    throw Error("the Vulkan loader supports only version " + version_string(volkGetInstanceVersion()) +
                "; flow4d-vk needs Vulkan 1.2 or newer");
  }
  std::vector<const char*> layers, extensions;
  VkInstanceCreateFlags flags = 0;
  if (has_instance_extension(VK_KHR_PORTABILITY_ENUMERATION_EXTENSION_NAME)) {
    // Lets layered implementations such as MoltenVK show up.
    extensions.push_back(VK_KHR_PORTABILITY_ENUMERATION_EXTENSION_NAME);
    flags |= VK_INSTANCE_CREATE_ENUMERATE_PORTABILITY_BIT_KHR;
  }
  VkDebugUtilsMessengerCreateInfoEXT messenger_info{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  VkValidationFeaturesEXT features{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
  static const VkValidationFeatureEnableEXT kSyncValidation =
      VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT;
  if (request.validation) {
    if (!has_layer(kValidationLayer)) {
      throw Error(std::string("validation was asked for (FLOW4D_VALIDATION=1 or a test run) but ") + kValidationLayer +
                  " is not installed (Debian: apt-get install vulkan-validationlayers)");
    }
    if (!has_instance_extension(VK_EXT_DEBUG_UTILS_EXTENSION_NAME)) {
      throw Error("validation needs VK_EXT_debug_utils, which this Vulkan loader does not offer");
    }
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    messenger_info.messageSeverity =
        VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    messenger_info.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                                 VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                                 VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    messenger_info.pfnUserCallback = request.callback;
    messenger_info.pUserData = request.user_data;
    // Synchronization validation too: Sequence leaves out barriers between commands that only share
    // inputs, and this is what proves each one it leaves out was not needed.
    if (has_instance_extension(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME, kValidationLayer)) {
      extensions.push_back(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
      features.enabledValidationFeatureCount = 1;
      features.pEnabledValidationFeatures = &kSyncValidation;
      features.pNext = &messenger_info;
    }
  }

  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "flow4d-vk";
  app.pEngineName = "flow4d-vk";
  app.apiVersion = VK_API_VERSION_1_2;
  VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  // The messenger in the chain also reports messages of create/destroy.
  info.pNext = !request.validation ? nullptr : features.pNext ? static_cast<const void*>(&features) : &messenger_info;
  info.flags = flags;
  info.pApplicationInfo = &app;
  info.enabledLayerCount = static_cast<uint32_t>(layers.size());
  info.ppEnabledLayerNames = layers.data();
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();

  Instance out;
  VkResult r = vkCreateInstance(&info, nullptr, &out.handle);
  if (r == VK_ERROR_INCOMPATIBLE_DRIVER) throw Error(std::string("no Vulkan driver found: ") + kNoDriverAdvice);
  check(r, "vkCreateInstance");
  volkLoadInstance(out.handle);  // device functions too, as loader trampolines
  if (request.validation) {
    auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(out.handle, "vkCreateDebugUtilsMessengerEXT"));
    out.destroy_messenger = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(out.handle, "vkDestroyDebugUtilsMessengerEXT"));
    r = create && out.destroy_messenger ? create(out.handle, &messenger_info, nullptr, &out.messenger)
                                        : VK_ERROR_EXTENSION_NOT_PRESENT;
    if (r != VK_SUCCESS) {
      vkDestroyInstance(out.handle, nullptr);
      check(r, "vkCreateDebugUtilsMessengerEXT");
    }
  }
  return out;
}

void destroy_instance(Instance& instance) {
  if (instance.messenger) instance.destroy_messenger(instance.handle, instance.messenger, nullptr);
  if (instance.handle) vkDestroyInstance(instance.handle, nullptr);
  instance = {};
}

std::vector<VkPhysicalDevice> physical_devices(VkInstance instance) {
  uint32_t n = 0;
  check(vkEnumeratePhysicalDevices(instance, &n, nullptr), "vkEnumeratePhysicalDevices");
  if (n == 0) throw Error(std::string("no Vulkan device found: ") + kNoDriverAdvice);
  std::vector<VkPhysicalDevice> devices(n);
  VkResult r = vkEnumeratePhysicalDevices(instance, &n, devices.data());
  if (r != VK_SUCCESS && r != VK_INCOMPLETE) check(r, "vkEnumeratePhysicalDevices");
  devices.resize(n);
  return devices;
}

uint32_t compute_queue_family(VkPhysicalDevice device) {
  uint32_t n = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(device, &n, nullptr);
  std::vector<VkQueueFamilyProperties> families(n);
  vkGetPhysicalDeviceQueueFamilyProperties(device, &n, families.data());
  // Prefer a family with timestamps (profiling), then one with graphics too (the universal queue is the
  // most widely tested path on every vendor).
  uint32_t best = UINT32_MAX;
  int best_score = -1;
  for (uint32_t i = 0; i < n; ++i) {
    if (!(families[i].queueFlags & VK_QUEUE_COMPUTE_BIT)) continue;
    int score =
        (families[i].timestampValidBits > 0 ? 2 : 0) + ((families[i].queueFlags & VK_QUEUE_GRAPHICS_BIT) ? 1 : 0);
    if (score > best_score) best = i, best_score = score;
  }
  return best;
}

DeviceInfo describe_device(VkPhysicalDevice device, uint32_t index) {
  VkPhysicalDeviceDriverProperties driver{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
  VkPhysicalDeviceSubgroupProperties subgroup{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  subgroup.pNext = &driver;
  VkPhysicalDeviceProperties2 props{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  props.pNext = &subgroup;
  const bool v12 = [&] {
    VkPhysicalDeviceProperties p;
    vkGetPhysicalDeviceProperties(device, &p);
    return p.apiVersion >= VK_API_VERSION_1_2;
  }();
  if (v12) {
    vkGetPhysicalDeviceProperties2(device, &props);
  } else {
    vkGetPhysicalDeviceProperties(device, &props.properties);
  }
  const VkPhysicalDeviceProperties& p = props.properties;
  const VkPhysicalDeviceLimits& l = p.limits;

  DeviceInfo d;
  d.index = index;
  d.name = p.deviceName;
  d.type = type_name(p.deviceType, &d.type_rank);
  d.vendor_id = p.vendorID;
  d.device_id = p.deviceID;
  d.api_version = version_string(p.apiVersion);
  d.driver_version = driver_version_string(p.vendorID, p.driverVersion);
  if (v12) {
    d.driver_name = driver.driverName;
    d.driver_info = driver.driverInfo;
    d.subgroup_size = subgroup.subgroupSize;
    const bool compute = subgroup.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT;
    d.subgroup_arithmetic = compute && (subgroup.supportedOperations & VK_SUBGROUP_FEATURE_ARITHMETIC_BIT);
    d.subgroup_ballot = compute && (subgroup.supportedOperations & VK_SUBGROUP_FEATURE_BALLOT_BIT);
    d.subgroup_shuffle = compute && (subgroup.supportedOperations & VK_SUBGROUP_FEATURE_SHUFFLE_BIT);
  }
  d.max_shared_memory = l.maxComputeSharedMemorySize;
  d.max_storage_buffer_range = l.maxStorageBufferRange;
  d.min_storage_buffer_offset_alignment = l.minStorageBufferOffsetAlignment;
  d.max_workgroup_invocations = l.maxComputeWorkGroupInvocations;
  for (int i = 0; i < 3; ++i) d.max_workgroup_count[i] = l.maxComputeWorkGroupCount[i];
  d.timestamp_period_ns = l.timestampPeriod;

  VkPhysicalDeviceMemoryProperties mem;
  vkGetPhysicalDeviceMemoryProperties(device, &mem);
  for (uint32_t h = 0; h < mem.memoryHeapCount; ++h) {
    if (mem.memoryHeaps[h].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT)
      d.device_local_bytes = std::max<uint64_t>(d.device_local_bytes, mem.memoryHeaps[h].size);
  }
  for (uint32_t t = 0; t < mem.memoryTypeCount; ++t) {
    const auto f = mem.memoryTypes[t].propertyFlags;
    if ((f & VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT) && (f & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) &&
        (f & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT))
      d.host_visible_device_memory = true;
  }

  if (v12) {
    VkPhysicalDeviceVulkan12Features f12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    VkPhysicalDeviceVulkan11Features f11{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES};
    f11.pNext = &f12;
    VkPhysicalDeviceFeatures2 f{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    f.pNext = &f11;
    vkGetPhysicalDeviceFeatures2(device, &f);
    d.shader_int64 = f.features.shaderInt64;
    d.shader_float16 = f12.shaderFloat16;
    d.storage_buffer_16bit = f11.storageBuffer16BitAccess;
    d.buffer_int64_atomics = f12.shaderBufferInt64Atomics;
  }

  const uint32_t family = compute_queue_family(device);
  if (family != UINT32_MAX) {
    uint32_t n = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(device, &n, nullptr);
    std::vector<VkQueueFamilyProperties> families(n);
    vkGetPhysicalDeviceQueueFamilyProperties(device, &n, families.data());
    d.timestamps = families[family].timestampValidBits > 0 && l.timestampPeriod > 0;
  }

  if (!v12) {
    d.unusable_reason = "Vulkan " + d.api_version + " < 1.2";
  } else if (family == UINT32_MAX) {
    d.unusable_reason = "no compute queue";
  } else {
    d.usable = true;
  }
  return d;
}

}  // namespace flow4d::vk

namespace flow4d {

std::vector<DeviceInfo> list_devices() {
  vk::Instance instance = vk::create_instance({});
  std::vector<DeviceInfo> out;
  try {
    auto devices = vk::physical_devices(instance.handle);
    for (uint32_t i = 0; i < devices.size(); ++i) out.push_back(vk::describe_device(devices[i], i));
  } catch (...) {
    vk::destroy_instance(instance);
    throw;
  }
  vk::destroy_instance(instance);
  return out;
}

const DeviceInfo& select_device(const std::vector<DeviceInfo>& devices, const std::string& selector) {
  auto listing = [&] {
    std::string s;
    for (const auto& d : devices)
      s += "\n  " + std::to_string(d.index) + ": " + d.name + " (" + d.type +
           (d.usable ? "" : ", unusable: " + d.unusable_reason) + ")";
    return s;
  };
  auto better = [](const DeviceInfo* a, const DeviceInfo& b) { return !a || b.type_rank > a->type_rank; };
  const DeviceInfo* pick = nullptr;
  if (selector.empty()) {
    for (const auto& d : devices)
      if (d.usable && better(pick, d)) pick = &d;
    if (!pick) throw Error("no usable Vulkan device (flow4d-vk needs Vulkan 1.2 and a compute queue):" + listing());
    return *pick;
  }
  if (std::all_of(selector.begin(), selector.end(), [](unsigned char c) { return std::isdigit(c); })) {
    const unsigned long index = selector.size() > 9 ? ~0ul : std::stoul(selector);
    if (index >= devices.size()) throw Error("device index " + selector + " is out of range; devices:" + listing());
    pick = &devices[index];
  } else {
    auto lower = [](std::string s) {
      for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      return s;
    };
    const std::string want = lower(selector);
    for (const auto& d : devices)
      if (lower(d.name).find(want) != std::string::npos && better(pick, d)) pick = &d;
    if (!pick) throw Error("no Vulkan device name contains '" + selector + "'; devices:" + listing());
  }
  if (!pick->usable)
    throw Error("device " + std::to_string(pick->index) + " (" + pick->name +
                ") cannot run flow4d-vk: " + pick->unusable_reason);
  return *pick;
}

}  // namespace flow4d
