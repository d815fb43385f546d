#version 450
#extension GL_GOOGLE_include_directive : require
// The 9 VFE features of points first .. first + n - 1 (docs/model.md §2): xyz, xyz minus its voxel's
// point mean, xyz minus its voxel's centre c * voxel + voxel / 2 + min. Zeros for dropped points.
// Row i of `features` is point first + i, so the host can bind the output in ranges.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Warped { float warped[]; };
layout(std430, binding = 1) readonly buffer PointSite { int point_site[]; };
layout(std430, binding = 2) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 3) readonly buffer Means { float site_mean[]; };
layout(std430, binding = 4) writeonly buffer Features { float features[]; };
layout(push_constant) uniform Push { vec4 min_voxel; uint first; uint n; } p;
#include "vfe_point.glsl"

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint point = p.first + i;
  int s = point_site[point];
  float f[9];
  for (uint k = 0; k < 9u; ++k) f[k] = 0.0;
  if (s >= 0) vfe_point_features(point, uint(s), f);
  for (uint k = 0; k < 9u; ++k) features[9u * i + k] = f[k];
}
