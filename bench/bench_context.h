#pragma once
// One Context for every Vulkan benchmark (validation off: it would dominate the timings).
#include "vk/context.h"

namespace flow4d::bench {

vk::Context& context();

}  // namespace flow4d::bench
