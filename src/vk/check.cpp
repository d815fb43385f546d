#include "vk/check.h"

namespace flow4d::vk {

// One case per line; without the semicolons clang-format would lay the macro calls out as one statement.
const char* result_name(VkResult r) {
  switch (r) {
#define NAME(x) \
  case x:       \
    return #x;
    // clang-format off
    NAME(VK_SUCCESS)
    NAME(VK_NOT_READY)
    NAME(VK_TIMEOUT)
    NAME(VK_INCOMPLETE)
    NAME(VK_ERROR_OUT_OF_HOST_MEMORY)
    NAME(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    NAME(VK_ERROR_INITIALIZATION_FAILED)
    NAME(VK_ERROR_DEVICE_LOST)
    NAME(VK_ERROR_MEMORY_MAP_FAILED)
    NAME(VK_ERROR_LAYER_NOT_PRESENT)
    NAME(VK_ERROR_EXTENSION_NOT_PRESENT)
    NAME(VK_ERROR_FEATURE_NOT_PRESENT)
    NAME(VK_ERROR_INCOMPATIBLE_DRIVER)
    NAME(VK_ERROR_TOO_MANY_OBJECTS)
    NAME(VK_ERROR_FORMAT_NOT_SUPPORTED)
    NAME(VK_ERROR_FRAGMENTED_POOL)
    NAME(VK_ERROR_OUT_OF_POOL_MEMORY)
    NAME(VK_ERROR_INVALID_SHADER_NV)
    NAME(VK_ERROR_UNKNOWN)
    // clang-format on
#undef NAME
    default:
      return "VkResult(unknown)";
  }
}

void throw_vk_error(VkResult r, const char* call) {
  std::string msg = std::string(call) + " failed: " + result_name(r);
  if (r == VK_ERROR_OUT_OF_DEVICE_MEMORY) msg += " (the device has too little memory for this input)";
  if (r == VK_ERROR_DEVICE_LOST) msg += " (the driver reset the device: a crash or a dispatch that ran too long)";
  throw Error(msg);
}

}  // namespace flow4d::vk
