#pragma once
// Exclusive prefix sum of uint32 on the device (shaders/scan_*.comp). CPU twin: ref::exclusive_scan.
#include <cstdint>

#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// out[i] = in[0] + ... + in[i-1] for i < n, and the sum of all n into `total` (4 bytes). Records into
// `seq`; intermediates are the Sequence's scratch buffers.
void exclusive_scan(vk::Sequence& seq, vk::BufferRange in, vk::BufferRange out, uint32_t n, vk::BufferRange total);

}  // namespace flow4d::ops
