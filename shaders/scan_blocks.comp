#version 450
#extension GL_GOOGLE_include_directive : require
// Exclusive scan of uint32, first level: each workgroup scans 4 * WG values (4 per invocation) and writes
// its block total. A fixed order of integer additions: the result is exact and deterministic.
layout(local_size_x_id = 15) in;            // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 15) const uint WG = 256;  // the same specialization constant, for the shared array
#include "flat_group.glsl"

layout(std430, binding = 0) readonly buffer In { uint values[]; };
layout(std430, binding = 1) writeonly buffer Out { uint prefix[]; };
layout(std430, binding = 2) writeonly buffer Sums { uint block_sums[]; };
layout(push_constant) uniform Push { uint n; uint blocks; } p;

shared uint partial[WG];

void main() {
  uint block = flat_group();
  if (block >= p.blocks) return;  // uniform per workgroup
  uint lid = gl_LocalInvocationID.x;
  uint base = block * (4u * WG) + lid * 4u;
  uint v[4];
  uint own = 0;
  for (uint j = 0; j < 4u; ++j) {
    v[j] = base + j < p.n ? values[base + j] : 0u;
    own += v[j];
  }
  partial[lid] = own;
  barrier();
  for (uint off = 1; off < WG; off <<= 1) {  // Hillis-Steele inclusive scan of the WG partials
    uint add = lid >= off ? partial[lid - off] : 0u;
    barrier();
    partial[lid] += add;
    barrier();
  }
  uint run = partial[lid] - own;
  for (uint j = 0; j < 4u; ++j) {
    if (base + j < p.n) prefix[base + j] = run;
    run += v[j];
  }
  if (lid == WG - 1u) block_sums[block] = partial[WG - 1u];
}
