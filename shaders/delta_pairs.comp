#version 450
#extension GL_GOOGLE_include_directive : require
// DeltaFlow's delta, step 1: each 4D site's (x, y, z) key with its index, pairs[i] = (key / T, i). The
// sites are in canonical order with t the fastest axis, so the pairs come out sorted by their 3D key.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint keys[]; };
layout(std430, binding = 1) writeonly buffer Pairs { uvec2 pairs[]; };
layout(push_constant) uniform Push { uint n, frames; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  pairs[i] = uvec2(keys[i] / p.frames, i);
}
