// Pooling with kernel = stride: a site's parent key floor(c / s) (NO_KEY beyond the output grid) and its
// offset index r = c mod s (row-major, t fastest), as ref::downsample defines them. The including shader
// declares the push constants `p.grid`, `p.out_grid` and `p.stride`.
#ifndef FLOW4D_POOL_PARENT_GLSL
#define FLOW4D_POOL_PARENT_GLSL
#include "keys.glsl"

uint pool_parent(uint site_key, out int offset) {
  ivec4 c = coord_of(site_key, p.grid);
  ivec4 o = c / p.stride;
  ivec4 r = c - o * p.stride;
  offset = ((r.x * p.stride.y + r.y) * p.stride.z + r.z) * p.stride.w + r.w;
  return in_grid(o, p.out_grid) ? key_of(o, p.out_grid) : NO_KEY;
}
#endif
