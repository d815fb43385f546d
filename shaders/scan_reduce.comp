#version 450
#extension GL_GOOGLE_include_directive : require
// Exclusive scan of uint32, first pass of reduce-then-scan: the total of each block of ITEMS * WG values.
// An invocation sums ITEMS consecutive values on its own, so the workgroup's tree (and its barriers, which
// llvmpipe pays for per invocation) runs once per ITEMS values, not once per value.
layout(local_size_x_id = 15) in;            // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 15) const uint WG = 256;  // the same specialization constant, for the shared array
#include "flat_group.glsl"
#include "scan_items.glsl"

layout(std430, binding = 0) readonly buffer In { uint values[]; };
layout(std430, binding = 1) writeonly buffer Sums { uint block_sums[]; };
layout(push_constant) uniform Push { uint n; uint blocks; } p;

shared uint partial[WG];

void main() {
  uint block = flat_group();
  if (block >= p.blocks) return;  // uniform per workgroup
  uint lid = gl_LocalInvocationID.x;
  uint base = block * (SCAN_ITEMS * WG) + lid * SCAN_ITEMS;
  uint own = 0;
  for (uint j = 0; j < SCAN_ITEMS; ++j) own += base + j < p.n ? values[base + j] : 0u;
  partial[lid] = own;
  barrier();
  for (uint half_width = WG / 2u; half_width > 0u; half_width >>= 1) {
    if (lid < half_width) partial[lid] += partial[lid + half_width];
    barrier();
  }
  if (lid == 0u) block_sums[block] = partial[0];
}
