#pragma once
// Turning VkResult failures into flow4d::Error with the call that failed.
#include <volk.h>

#include <string>

#include "flow4d/error.h"

namespace flow4d::vk {

const char* result_name(VkResult r);

[[noreturn]] void throw_vk_error(VkResult r, const char* call);

inline void check(VkResult r, const char* call) {
  if (r != VK_SUCCESS) throw_vk_error(r, call);
}

}  // namespace flow4d::vk

#define FLOW4D_VK(call) ::flow4d::vk::check((call), #call)
