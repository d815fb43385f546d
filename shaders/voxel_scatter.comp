#version 450
#extension GL_GOOGLE_include_directive : require
// Bitmap voxelization, step 2: each kept point's (key, point) pair into a free slot of its site's run,
// [site_start[site], site_start[site + 1]); the slot comes from counting the site's size down, so which
// point gets which slot depends on the order points run in. Slots are handed out from the run's start, so
// where points run roughly in index order (as devices mostly run them) the run comes out nearly sorted,
// which segment_mean.comp (ORDER_RUNS) then only reads, sorting just the runs that are not.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
// Tests only (ops::VoxelizePath::bitmap_reversed): slots handed out from the run's end, so the runs come
// out in reverse and segment_mean.comp must sort every run of two or more.
layout(constant_id = 0) const bool FROM_END = false;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keyed { uvec2 keyed[]; };
layout(std430, binding = 1) readonly buffer PointSite { int point_site[]; };
layout(std430, binding = 2) readonly buffer Starts { uint site_start[]; };
layout(std430, binding = 3) buffer Sizes { uint site_size[]; };  // counted down to 0
layout(std430, binding = 4) writeonly buffer Pairs { uvec2 pairs[]; };
layout(push_constant) uniform Push { uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  int site = point_site[i];
  if (site < 0) return;
  uint left = atomicAdd(site_size[site], 0xFFFFFFFFu);  // the slots still free, this one included
  pairs[FROM_END ? site_start[site] + left - 1u : site_start[site + 1] - left] = keyed[i];
}
