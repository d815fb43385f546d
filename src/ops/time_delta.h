#pragma once
// DeltaFlow's delta on the device (shaders/delta_pairs.comp, time_delta.comp; the definition and its
// formula: host_ref/time_delta.h): the frames' voxel features on a 4D site set folded into one 3D tensor
// over the union of their (x, y, z) sites.
#include <cstdint>

#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

struct TimeDeltaOutput {
  vk::Buffer* keys = nullptr;      // >= n uints: the 3D sites' keys (grid t = 1), canonical order
  vk::Buffer* features = nullptr;  // >= n * channels floats: one row per 3D site
  vk::BufferRange count;           // 4 bytes: the number of 3D sites
};

// `keys` (n 4D site keys in canonical order on a grid whose t is `frames`), `rows` (n x channels) and
// `coefficients` (frames - 1 floats, ref::delta_coefficients) -> the delta, recorded into `seq`.
void time_delta(vk::Sequence& seq, vk::Buffer& keys, vk::Buffer& rows, uint32_t n, uint32_t channels, uint32_t frames,
                vk::Buffer& coefficients, const TimeDeltaOutput& out);

}  // namespace flow4d::ops
