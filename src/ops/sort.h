#pragma once
// Radix sort of (key, value) uint32 pairs on the device (shaders/radix_*.comp): LSD over 4-bit digits,
// each pass a per-tile count, an exclusive scan and a stable scatter (reduce-then-scan: no atomics, no
// forward-progress assumption, any subgroup size). CPU twin: ref::sort_pairs.
#include <cstdint>

#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// The length a pair buffer is given (a power of two, at least 1024): the slots past the pairs hold
// 0xFFFFFFFF padding, which ops after the sort (unique_runs) read as "no key".
uint32_t sort_capacity(uint32_t n);

// Sorts the first n pairs (uvec2: key, value) by key, stably: pairs with equal keys keep their order.
// Every caller writes value = position, so this is the order by key, then value. Slots past n are not
// touched. `max_invocations` caps the workgroup size below the device's (0: no cap), which is how tests
// run the path small devices take. `key_bits` < 32 promises keys below 2^key_bits and sorts by those bits
// only (one pass per 4). Records into `seq` (scratch: one more n-pair buffer and the counts).
void sort_pairs(vk::Sequence& seq, vk::Buffer& pairs, uint32_t n, uint32_t max_invocations = 0, uint32_t key_bits = 32);

// The key_bits for keys of a grid of `volume` cells (< 2^32 - 1): enough that every key is below
// 2^key_bits - 1, so 0xFFFFFFFF ("no key", e.g. a point out of range) still sorts after every key and the
// result is the full sort's, in fewer passes.
uint32_t grid_key_bits(uint64_t volume);

}  // namespace flow4d::ops
