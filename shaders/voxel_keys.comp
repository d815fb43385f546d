#version 450
#extension GL_GOOGLE_include_directive : require
// Voxel key of each warped point of one frame, paired with the point's index for sorting; NO_KEY for
// points that are NaN or outside the range. Cell = floor(fl32(fl32(p - min) / voxel)), exactly.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"
#include "exact_cell.glsl"

layout(std430, binding = 0) readonly buffer Warped { float warped[]; };
layout(std430, binding = 1) writeonly buffer Pairs { uvec2 pairs[]; };
layout(push_constant) uniform Push { vec4 min_voxel; uvec4 grid; uint base; uint n; uint t; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint point = p.base + i;
  ivec4 c = ivec4(0, 0, 0, int(p.t));
  for (int a = 0; a < 3; ++a) {
    precise float d = warped[3u * point + uint(a)] - p.min_voxel[a];
    c[a] = exact_cell(d, p.min_voxel.w);
  }
  pairs[point] = uvec2(in_grid(c, p.grid) ? key_of(c, p.grid) : NO_KEY, point);
}
