#pragma once
// One Context for every Vulkan benchmark (validation off: it would dominate the timings).
#include <cstdint>

#include "vk/context.h"
#include "vk/sequence.h"

namespace flow4d::bench {

vk::Context& context();
// The GPU time of every dispatch a sequence has timed so far, summed.
uint64_t gpu_ns(const vk::Sequence& seq);

}  // namespace flow4d::bench
