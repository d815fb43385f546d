// Shared by kmap_submanifold.comp and kmap_submanifold_mirror.comp: the kernel's extent and the level's
// grid as specialization constants 0-7 (ops/kernel_map.cpp: submanifold_spec), so decoding an offset and
// a key divides by constants, which compile to multiplies (lavapipe has no vector integer division).
// Offsets are row-major over the kernel dims, t fastest (docs/model.md §4).
#ifndef FLOW4D_SUBMANIFOLD_OFFSET_GLSL
#define FLOW4D_SUBMANIFOLD_OFFSET_GLSL
#include "keys.glsl"

layout(constant_id = 0) const uint KX = 3;
layout(constant_id = 1) const uint KY = 3;
layout(constant_id = 2) const uint KZ = 3;
layout(constant_id = 3) const uint KW = 1;
layout(constant_id = 4) const uint GX = 1;
layout(constant_id = 5) const uint GY = 1;
layout(constant_id = 6) const uint GZ = 1;
layout(constant_id = 7) const uint GW = 1;
const uint K = KX * KY * KZ * KW;
const uvec4 GRID = uvec4(GX, GY, GZ, GW);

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
