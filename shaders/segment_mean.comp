#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// Mean of each site's rows (CHANNELS floats per row), summed in sorted order (ascending item index
// within a site) and divided by the count: one invocation per site, no atomics, so runs are identical.
// The channel count is a specialization constant: the sums stay in registers (an array indexed by a
// loop counter would live in memory on lavapipe), and each point's pair is read once, not once a channel.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint CHANNELS = 3;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 1) readonly buffer Starts { uint site_start[]; };
layout(std430, binding = 2) readonly buffer Rows { float rows[]; };
layout(std430, binding = 3) writeonly buffer Means { float means[]; };
layout(std430, binding = 4) readonly buffer Count { uint site_count[]; };

void main() {
  uint site = flat_index();
  if (site >= site_count[0]) return;
  uint first = site_start[site], last = site_start[site + 1u];
  float sum[CHANNELS];
  [[unroll]] for (uint c = 0u; c < CHANNELS; ++c) sum[c] = 0.0;
  for (uint j = first; j < last; ++j) {
    uint row = pairs[j].y * CHANNELS;
    [[unroll]] for (uint c = 0u; c < CHANNELS; ++c) sum[c] += rows[row + c];
  }
  float n = float(last - first);
  [[unroll]] for (uint c = 0u; c < CHANNELS; ++c) means[site * CHANNELS + c] = sum[c] / n;
}
