#version 450
#extension GL_GOOGLE_include_directive : require
// Bitonic sort of (key, value) pairs, the steps that stay inside one chunk of 2 x local size elements, in
// shared memory. MODE 0 sorts every chunk from scratch (stages k = 2 .. CHUNK); MODE 1 finishes stage
// p.k (> CHUNK) with its strides j = CHUNK / 2 .. 1. Pairs compare by key, then value: a total order, so
// the result is unique. The local size is a specialization constant: the host fits it to the device.
layout(local_size_x_id = 1) in;
layout(constant_id = 0) const uint MODE = 0;
layout(constant_id = 1) const uint HALF = 512;  // invocations; a chunk is 2 * HALF pairs
const uint CHUNK = 2u * HALF;
#include "flat_group.glsl"

layout(std430, binding = 0) buffer Pairs { uvec2 pairs[]; };
layout(push_constant) uniform Push { uint k; uint chunks; } p;

shared uvec2 s[CHUNK];

bool after(uvec2 a, uvec2 b) { return a.x > b.x || (a.x == b.x && a.y > b.y); }

void main() {
  if (flat_group() >= p.chunks) return;  // uniform per workgroup
  uint lid = gl_LocalInvocationID.x;
  uint base = flat_group() * CHUNK;
  s[lid] = pairs[base + lid];
  s[lid + HALF] = pairs[base + lid + HALF];
  barrier();
  uint k_first = MODE == 0u ? 2u : p.k;
  uint k_last = MODE == 0u ? CHUNK : p.k;
  for (uint k = k_first; k <= k_last; k <<= 1) {
    for (uint j = min(k >> 1, HALF); j > 0u; j >>= 1) {
      uint i = 2u * j * (lid / j) + (lid % j);
      uint l = i + j;
      bool ascending = ((base + i) & k) == 0u;
      uvec2 a = s[i], b = s[l];
      if (after(a, b) == ascending && a != b) {
        s[i] = b;
        s[l] = a;
      }
      barrier();
    }
  }
  pairs[base + lid] = s[lid];
  pairs[base + lid + HALF] = s[lid + HALF];
}
