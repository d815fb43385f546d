#version 450
#extension GL_GOOGLE_include_directive : require
// One frame's points warped into the reference ego frame and given their voxel keys in one pass:
// x' = ((r00*x + r01*y) + r02*z) + t0, every operation separately rounded (`precise` forbids fused
// multiply-add) so the CPU matches bit for bit; then cell = floor(fl32(fl32(x' - min) / voxel)), exactly,
// and the key paired with the point's index for sorting, NO_KEY for points that are NaN or outside the
// range. One pass instead of a warp and a key pass saves reading every warped point back.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"
#include "exact_cell.glsl"

layout(std430, binding = 0) readonly buffer Points { float points[]; };
layout(std430, binding = 1) writeonly buffer Warped { float warped[]; };
layout(std430, binding = 2) writeonly buffer Pairs { uvec2 pairs[]; };
layout(push_constant) uniform Push { vec4 row[3]; vec4 min_voxel; uvec4 grid; uint base; uint n; uint t; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint point = p.base + i;
  uint at = 3u * point;
  float x = points[at], y = points[at + 1u], z = points[at + 2u];
  ivec4 c = ivec4(0, 0, 0, int(p.t));
  for (int r = 0; r < 3; ++r) {
    precise float a = p.row[r].x * x;
    precise float b = p.row[r].y * y;
    precise float s = a + b;
    precise float cz = p.row[r].z * z;
    precise float s2 = s + cz;
    precise float w = s2 + p.row[r].w;
    warped[at + uint(r)] = w;
    precise float d = w - p.min_voxel[r];
    c[r] = exact_cell(d, p.min_voxel.w);
  }
  pairs[point] = uvec2(in_grid(c, p.grid) ? key_of(c, p.grid) : NO_KEY, point);
}
