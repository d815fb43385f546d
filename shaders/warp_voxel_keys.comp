#version 450
#extension GL_GOOGLE_include_directive : require
// One frame's points warped into the reference ego frame and given their voxel keys in one pass:
// x' = ((r00*x + r01*y) + r02*z) + t0, every operation separately rounded (`precise` forbids fused
// multiply-add) so the CPU matches bit for bit; then cell = floor(fl32(fl32(x' - min) / voxel)), exactly,
// and the key paired with the point's index for sorting, NO_KEY for points that are NaN or outside the
// range. One pass instead of a warp and a key pass saves reading every warped point back. With
// MARK_BITMAP (ops::voxelize's bitmap path) the point also sets its cell's bit in an occupancy bitmap of
// the grid; OR is order-free, so the bitmap does not depend on the order points run in. The frame's pose
// and its real point count are read from buffers, not pushed, so a recorded command buffer can be replayed
// for another sample: the dispatch covers the frame's padded count, and points past the real count get
// NO_KEY without being read.
layout(local_size_x_id = 15) in;
// Tests only (ops::voxelize's quotient_error_ulps): the quotient this many ulps off, as a device's
// division may be; 0 everywhere else, where it folds away.
layout(constant_id = 0) const uint QUOTIENT_ERROR_ULPS = 0;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 1) const bool MARK_BITMAP = false;  // false: binding 3 is not used
#include "index.glsl"
#include "keys.glsl"
#include "exact_cell.glsl"

layout(std430, binding = 0) readonly buffer Points { float points[]; };
layout(std430, binding = 1) writeonly buffer Warped { float warped[]; };
layout(std430, binding = 2) writeonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 3) buffer Bitmap { uint bitmap[]; };
layout(std430, binding = 4) readonly buffer Poses { vec4 pose_rows[]; };  // 3 rows (r0 r1 r2 t) per frame
layout(std430, binding = 5) readonly buffer Counts { uint real_count[]; };  // per frame
layout(push_constant) uniform Push { vec4 min_voxel; uvec4 grid; uint base; uint n; uint t; uint pose; } p;

// ((r.x * x + r.y * y) + r.z * z) + r.w, each operation rounded on its own.
float warp_axis(vec4 r, float x, float y, float z) {
  precise float a = r.x * x;
  precise float b = r.y * y;
  precise float s = a + b;
  precise float cz = r.z * z;
  precise float s2 = s + cz;
  precise float w = s2 + r.w;
  return w;
}

int cell_of(float d, uint point) {
  float q = d / p.min_voxel.w;
  if (QUOTIENT_ERROR_ULPS != 0u && q > 0.0 && !isinf(q)) {
    uint bits = floatBitsToUint(q);
    q = uintBitsToFloat((point & 1u) == 0u ? bits + QUOTIENT_ERROR_ULPS : bits - QUOTIENT_ERROR_ULPS);
  }
  return exact_cell(d, p.min_voxel.w, q);
}

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint point = p.base + i;
  uint at = 3u * point;
  if (i >= real_count[p.pose]) {  // padding: fixed values, so every buffer holds the same bytes run to run
    warped[at] = 0.0;
    warped[at + 1u] = 0.0;
    warped[at + 2u] = 0.0;
    pairs[point] = uvec2(NO_KEY, point);
    return;
  }
  float x = points[at], y = points[at + 1u], z = points[at + 2u];
  // Written out per axis, not as a loop over r: lavapipe keeps a vector indexed by a loop counter in
  // memory, a per-lane load and store for every access.
  const vec4 r0 = pose_rows[3u * p.pose], r1 = pose_rows[3u * p.pose + 1u], r2 = pose_rows[3u * p.pose + 2u];
  const float wx = warp_axis(r0, x, y, z), wy = warp_axis(r1, x, y, z), wz = warp_axis(r2, x, y, z);
  warped[at] = wx;
  warped[at + 1u] = wy;
  warped[at + 2u] = wz;
  precise float dx = wx - p.min_voxel.x;
  precise float dy = wy - p.min_voxel.y;
  precise float dz = wz - p.min_voxel.z;
  const ivec4 c = ivec4(cell_of(dx, point), cell_of(dy, point), cell_of(dz, point), int(p.t));
  const uint key = in_grid(c, p.grid) ? key_of(c, p.grid) : NO_KEY;
  pairs[point] = uvec2(key, point);
  if (!MARK_BITMAP || key == NO_KEY) return;
  const uint bit = 1u << (key & 31u);
  if ((bitmap[key >> 5] & bit) == 0u) atomicOr(bitmap[key >> 5], bit);  // most points of a voxel find it set
}
