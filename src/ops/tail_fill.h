#pragma once
// Rows of a buffer past a count the host does not know yet (shaders/fill_tail.comp). A sample recorded
// with guessed sizes (src/model/vulkan_network.cpp) makes the rows past each level's real count inert
// before anything reads them. CPU twin: ref::fill_tail.
#include <cstdint>

#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// target[i] = value for counts[count_index] <= i < size (uint32 entries). Records into `seq`.
void fill_tail(vk::Sequence& seq, vk::Buffer& counts, uint32_t count_index, vk::Buffer& target, uint32_t size,
               uint32_t value);
// target[i] = target[counts[count_index]] for counts[count_index] < i < size: a start-offset array whose
// rows past the count become empty runs.
void repeat_tail(vk::Sequence& seq, vk::Buffer& counts, uint32_t count_index, vk::Buffer& target, uint32_t size);

}  // namespace flow4d::ops
