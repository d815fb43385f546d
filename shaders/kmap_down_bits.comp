#version 450
#extension GL_GOOGLE_include_directive : require
// Bitmap pooling, step 2: the number of parents in each group of bitmap words, for the exclusive scan
// that gives each group's first output row.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "pool_bitmap.glsl"

layout(std430, binding = 0) readonly buffer Bitmap { uint bitmap[]; };
layout(std430, binding = 1) writeonly buffer Counts { uint counts[]; };
layout(push_constant) uniform Push { uint groups; } p;

void main() {
  uint g = flat_index();
  if (g >= p.groups) return;
  uint sum = 0;
  for (uint w = g * GROUP_WORDS; w < (g + 1) * GROUP_WORDS; ++w) sum += uint(bitCount(bitmap[w]));
  counts[g] = sum;
}
