#pragma once
// Host wrapper of shaders/axpy.comp, the runtime self-test kernel. CPU twin: host_ref/axpy.h.
#include <cstdint>

#include "vk/buffer.h"

namespace flow4d::vk {
class Sequence;
}

namespace flow4d::ops {

// Records y[i] = a * x[i] + y[i] + bias over n floats. Buffers larger than the device's binding limit are
// processed in ranges. `bias` is a specialization constant, so each distinct value is its own pipeline.
void axpy(vk::Sequence& seq, vk::Buffer& x, vk::Buffer& y, uint64_t n, float a, float bias = 0.0f);

}  // namespace flow4d::ops
