// Shared by kmap_submanifold.comp and kmap_submanifold_mirror.comp: the kernel's extent as specialization
// constants 0-3 and the level's grid as 4-7 (grid_constants.glsl; host: ops/kernel_map.cpp), so decoding
// an offset and a key divides by constants.
// Offsets are row-major over the kernel dims, t fastest (docs/model.md §4).
#ifndef FLOW4D_SUBMANIFOLD_OFFSET_GLSL
#define FLOW4D_SUBMANIFOLD_OFFSET_GLSL
#include "grid_constants.glsl"
#include "keys.glsl"

layout(constant_id = 0) const uint KX = 3;
layout(constant_id = 1) const uint KY = 3;
layout(constant_id = 2) const uint KZ = 3;
layout(constant_id = 3) const uint KW = 1;
const uint K = KX * KY * KZ * KW;

// The coordinates of site `key`'s neighbour through offset k (possibly outside the grid).
ivec4 neighbour_of(uint key, uint k) {
  uvec4 r;
  r.w = k % KW; k /= KW;
  r.z = k % KZ; k /= KZ;
  r.y = k % KY;
  r.x = k / KY;
  return coord_of(key, GRID) + ivec4(r) - ivec4(uvec4(KX, KY, KZ, KW) / 2u);
}
#endif
