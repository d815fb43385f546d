#pragma once
// Bitonic sort of (key, value) uint32 pairs on the device (shaders/sort_*.comp). CPU twin: ref::sort_pairs.
#include <cstdint>

#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// The padded length a pair buffer needs: a power of two, at least one 1024-pair chunk.
uint32_t sort_capacity(uint32_t n);

// Sorts `capacity` pairs (uvec2: key, value) ascending by key then value. Pad unused slots with
// 0xFFFFFFFF pairs so they sort to the end. `max_invocations` caps the workgroup size below the device's
// (0: no cap), which is how tests run the path small devices take.
void sort_pairs(vk::Sequence& seq, vk::Buffer& pairs, uint32_t capacity, uint32_t max_invocations = 0);

}  // namespace flow4d::ops
