// The 9 VFE features of one point (docs/model.md §2), shared by vfe_features.comp (per point) and
// vfe_voxel.comp (fused with the linear layer and the mean), so both compute the same floats.
// Needs buffers warped[] (3 per point), site_keys[], site_mean[] (3 per site) and push fields
// p.min_voxel (min xyz, voxel) declared before it is included; the grid comes as specialization constants.
#ifndef FLOW4D_VFE_POINT_GLSL
#define FLOW4D_VFE_POINT_GLSL
#include "grid_constants.glsl"  // ops/vfe.cpp: with_grid
#include "keys.glsl"

void vfe_point_features(uint point, uint site, out float f[9]) {
  ivec4 c = coord_of(site_keys[site], GRID);
  float half_voxel = p.min_voxel.w * 0.5;
  for (int a = 0; a < 3; ++a) {
    float x = warped[3u * point + uint(a)];
    precise float scaled = float(c[a]) * p.min_voxel.w;
    precise float centre = (scaled + half_voxel) + p.min_voxel[a];
    precise float to_mean = x - site_mean[3u * site + uint(a)];
    precise float to_centre = x - centre;
    f[a] = x;
    f[3 + a] = to_mean;
    f[6 + a] = to_centre;
  }
}
#endif
