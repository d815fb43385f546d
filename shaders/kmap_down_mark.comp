#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling through an occupancy bitmap of the coarse grid (ops::downsample's path when the bitmap is small),
// step 1: each site sets its parent's bit and keeps its parent key (NO_KEY beyond the output grid; made a
// row by kmap_down_rank.comp) and its offset index. OR is order-free, so the bitmap is the same whatever
// order the sites run in. The site count is read on the device (counts[level]): in a chain of poolings it
// is the previous pooling's result, and the dispatch covers an upper bound.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 1) buffer Bitmap { uint bitmap[]; };
layout(std430, binding = 2) writeonly buffer Parents { uint parent_keys[]; };
layout(std430, binding = 3) writeonly buffer Offsets { int offsets[]; };
layout(std430, binding = 4) readonly buffer Counts { uint counts[]; };
layout(push_constant) uniform Push { uint level; } p;
#include "pool_parent.glsl"

void main() {
  uint i = flat_index();
  if (i >= counts[p.level]) {  // the rows a guessed size holds past the count: no parent
    parent_keys[i] = NO_KEY;
    return;
  }
  int offset;
  uint key = pool_parent(site_keys[i], offset);
  offsets[i] = offset;
  parent_keys[i] = key;
  if (key == NO_KEY) return;
  uint bit = 1u << (key & 31u);
  if ((bitmap[key >> 5] & bit) == 0u) atomicOr(bitmap[key >> 5], bit);  // most siblings find it set
}
