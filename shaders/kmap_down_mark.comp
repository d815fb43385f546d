#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling through an occupancy bitmap of the coarse grid (ops::downsample's path when the bitmap is small),
// step 1: each site sets its parent's bit and keeps its parent key (NO_KEY beyond the output grid; made a
// row by kmap_down_rank.comp) and its offset index. OR is order-free, so the bitmap is the same whatever
// order the sites run in.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 1) buffer Bitmap { uint bitmap[]; };
layout(std430, binding = 2) writeonly buffer Parents { uint parent_keys[]; };
layout(std430, binding = 3) writeonly buffer Offsets { int offsets[]; };
layout(push_constant) uniform Push { uvec4 grid; uvec4 out_grid; ivec4 stride; uint n; } p;
#include "pool_parent.glsl"

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  int offset;
  uint key = pool_parent(site_keys[i], offset);
  offsets[i] = offset;
  parent_keys[i] = key;
  if (key == NO_KEY) return;
  uint bit = 1u << (key & 31u);
  if ((bitmap[key >> 5] & bit) == 0u) atomicOr(bitmap[key >> 5], bit);  // most siblings find it set
}
