#version 450
#extension GL_GOOGLE_include_directive : require
// The 9 VFE features of each point (docs/model.md §2): xyz, xyz minus its voxel's point mean, xyz minus
// its voxel's centre c * voxel + voxel / 2 + min. Zeros for dropped points.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"

layout(std430, binding = 0) readonly buffer Warped { float warped[]; };
layout(std430, binding = 1) readonly buffer PointSite { int point_site[]; };
layout(std430, binding = 2) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 3) readonly buffer Means { float site_mean[]; };
layout(std430, binding = 4) writeonly buffer Features { float features[]; };
layout(push_constant) uniform Push { vec4 min_voxel; uvec4 grid; uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  int s = point_site[i];
  if (s < 0) {
    for (uint f = 0; f < 9u; ++f) features[9u * i + f] = 0.0;
    return;
  }
  ivec4 c = coord_of(site_keys[s], p.grid);
  float half_voxel = p.min_voxel.w * 0.5;
  for (int a = 0; a < 3; ++a) {
    float x = warped[3u * i + uint(a)];
    precise float scaled = float(c[a]) * p.min_voxel.w;
    precise float centre = (scaled + half_voxel) + p.min_voxel[a];
    precise float to_mean = x - site_mean[3u * uint(s) + uint(a)];
    precise float to_centre = x - centre;
    features[9u * i + uint(a)] = x;
    features[9u * i + 3u + uint(a)] = to_mean;
    features[9u * i + 6u + uint(a)] = to_centre;
  }
}
