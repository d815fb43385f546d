#version 450
#extension GL_GOOGLE_include_directive : require
// Bitonic sort of (key, value) pairs, the steps that stay inside one 1024-element chunk, in shared memory.
// MODE 0 sorts every chunk from scratch (stages k = 2 .. 1024); MODE 1 finishes stage p.k (> 1024) with
// its strides j = 512 .. 1. Pairs compare by key, then value: a total order, so the result is unique.
layout(local_size_x = 512) in;
layout(constant_id = 0) const uint MODE = 0;
#include "flat_group.glsl"

layout(std430, binding = 0) buffer Pairs { uvec2 pairs[]; };
layout(push_constant) uniform Push { uint k; uint chunks; } p;

shared uvec2 s[1024];

bool after(uvec2 a, uvec2 b) { return a.x > b.x || (a.x == b.x && a.y > b.y); }

void main() {
  if (flat_group() >= p.chunks) return;  // uniform per workgroup
  uint lid = gl_LocalInvocationID.x;
  uint base = flat_group() * 1024u;
  s[lid] = pairs[base + lid];
  s[lid + 512u] = pairs[base + lid + 512u];
  barrier();
  uint k_first = MODE == 0u ? 2u : p.k;
  uint k_last = MODE == 0u ? 1024u : p.k;
  for (uint k = k_first; k <= k_last; k <<= 1) {
    for (uint j = min(k >> 1, 512u); j > 0u; j >>= 1) {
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
  pairs[base + lid + 512u] = s[lid + 512u];
}
