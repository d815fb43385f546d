// Pooling with kernel = stride: a site's parent key floor(c / s) (NO_KEY beyond the output grid) and its
// offset index r = c mod s (row-major, t fastest), as ref::downsample defines them. The stride is
// specialization constants 0-3 and the input grid 4-7 (ops/pooling_map.cpp: parent_spec), so decoding a key
// and dividing by the stride divide by constants, which compile to multiplies (lavapipe loops over lanes
// for a division by a pushed value).
#ifndef FLOW4D_POOL_PARENT_GLSL
#define FLOW4D_POOL_PARENT_GLSL
#include "grid_constants.glsl"
#include "keys.glsl"

layout(constant_id = 0) const uint POOL_SX = 1;
layout(constant_id = 1) const uint POOL_SY = 1;
layout(constant_id = 2) const uint POOL_SZ = 1;
layout(constant_id = 3) const uint POOL_SW = 1;

uint pool_parent(uint site_key, out int offset) {
  const uvec4 grid = GRID;
  const uvec4 stride = uvec4(POOL_SX, POOL_SY, POOL_SZ, POOL_SW);
  const uvec4 out_grid = grid / stride;  // ref::downsampled_grid
  uvec4 c = uvec4(coord_of(site_key, grid));  // decoded from a key: never negative
  uvec4 o = c / stride;
  uvec4 r = c - o * stride;
  offset = int(((r.x * stride.y + r.y) * stride.z + r.z) * stride.w + r.w);
  return in_grid(ivec4(o), out_grid) ? key_of(ivec4(o), out_grid) : NO_KEY;
}
#endif
