#version 450
#extension GL_GOOGLE_include_directive : require
// Bitmap pooling, step 3: the output keys in ascending order (canonical, as ref::downsample defines it):
// a group's set bits, lowest first, from the group's first row on.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "pool_bitmap.glsl"

layout(std430, binding = 0) readonly buffer Bitmap { uint bitmap[]; };
layout(std430, binding = 1) readonly buffer FirstRows { uint first_row[]; };
layout(std430, binding = 2) writeonly buffer OutKeys { uint out_keys[]; };
layout(push_constant) uniform Push { uint groups; } p;

void main() {
  uint g = flat_index();
  if (g >= p.groups) return;
  uint row = first_row[g];
  for (uint w = g * GROUP_WORDS; w < (g + 1) * GROUP_WORDS; ++w) {
    for (uint bits = bitmap[w]; bits != 0u; bits &= bits - 1u) out_keys[row++] = w * 32u + uint(findLSB(bits));
  }
}
