#version 450
#extension GL_GOOGLE_include_directive : require
// Exclusive scan, second level: add each block's scanned offset to its prefixes.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) buffer Out { uint prefix[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint block_offsets[]; };
layout(push_constant) uniform Push { uint n; uint block; } p;

void main() {
  uint i = flat_index();
  if (i < p.n) prefix[i] += block_offsets[i / p.block];
}
