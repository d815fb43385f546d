#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// Radix sort, pass step 1 of 2 (reduce): the digit histogram of each tile, written digit-major
// (counts[digit * tiles + tile]) so that one exclusive scan of it gives every (digit, tile) its first
// output slot, and each invocation's own counts (packed as common/radix.glsl does), which spare the
// scatter counting again. No atomics and no inter-workgroup communication: any device, any subgroup size.
layout(constant_id = 0) const uint WG = 64;  // invocations per workgroup (the host picks)
layout(local_size_x_id = 0) in;
#include "flat_group.glsl"
#include "radix.glsl"

layout(std430, binding = 0) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 1) writeonly buffer Counts { uint counts[]; };
layout(std430, binding = 2) writeonly buffer Mine { uvec4 invocation_counts[]; };  // for the scatter
layout(push_constant) uniform Push { uint n; uint shift; uint tiles; } p;

shared uint partial[RADIX][WG];

void main() {
  uint tile = flat_group();
  if (tile >= p.tiles) return;  // uniform per workgroup
  uint lid = gl_LocalInvocationID.x;
  uvec4 mine = uvec4(0u);
  uint first = (tile * WG + lid) * ITEMS;
  for (uint k = 0; k < ITEMS; ++k)
    if (first + k < p.n) mine += count_one(digit_of(pairs[first + k].x, p.shift));
  invocation_counts[tile * WG + lid] = mine;
  [[unroll]] for (uint d = 0; d < RADIX; ++d) partial[d][lid] = count_of(mine, d);
  barrier();
  if (lid < RADIX) {
    uint sum = 0u;
    for (uint i = 0; i < WG; ++i) sum += partial[lid][i];
    counts[lid * p.tiles + tile] = sum;
  }
}
