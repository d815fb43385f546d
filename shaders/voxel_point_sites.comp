#version 450
#extension GL_GOOGLE_include_directive : require
// Bitmap voxelization (ops::voxelize), step 1 after the bitmap's rows: each point's site is its cell's rank
// among the occupied cells (-1 for a dropped point), and the point counts itself into its site's size. The
// sizes are sums of ones, so they do not depend on the order points run in.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"
#include "pool_bitmap.glsl"

layout(std430, binding = 0) readonly buffer Keyed { uvec2 keyed[]; };  // (key, point) in point order
layout(std430, binding = 1) readonly buffer Bitmap { uint bitmap[]; };
layout(std430, binding = 2) readonly buffer FirstRows { uint first_row[]; };
layout(std430, binding = 3) writeonly buffer PointSite { int point_site[]; };
layout(std430, binding = 4) buffer Sizes { uint site_size[]; };
layout(push_constant) uniform Push { uint n; } p;
#include "bitmap_rank.glsl"

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint key = keyed[i].x;
  if (key == NO_KEY) {
    point_site[i] = -1;
    return;
  }
  uint site = bitmap_rank(key);
  point_site[i] = int(site);
  atomicAdd(site_size[site], 1u);
}
