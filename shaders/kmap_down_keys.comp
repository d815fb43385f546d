#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling with kernel = stride: each input site's output key floor(c / s) (NO_KEY beyond the output grid),
// paired with the input row for sorting, and its offset index r = c mod s (row-major, t fastest).
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 1) writeonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 2) writeonly buffer Offsets { int offsets[]; };
layout(push_constant) uniform Push { uvec4 grid; uvec4 out_grid; ivec4 stride; uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  ivec4 c = coord_of(site_keys[i], p.grid);
  ivec4 o = c / p.stride;
  ivec4 r = c - o * p.stride;
  offsets[i] = ((r.x * p.stride.y + r.y) * p.stride.z + r.z) * p.stride.w + r.w;
  pairs[i] = uvec2(in_grid(o, p.out_grid) ? key_of(o, p.out_grid) : NO_KEY, i);
}
