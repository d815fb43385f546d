#version 450
#extension GL_GOOGLE_include_directive : require
// The VFE in one pass (docs/model.md §2): for each site, the mean over its points of
// ReLU(features(point) W + bias), with the point features, the sum over the 9 inputs and the sum over
// the points in the same order as vfe_features -> rows_linear -> segment_mean, without the per-point
// 16-channel rows in between (64 bytes a point: more than one binding holds for millions of points).
// One invocation per (site, group of CHANNELS consecutive channels) of sites first .. first + n - 1; row i
// of `out` is site first + i. An invocation computes each point's features once for its CHANNELS channels.
// The group size trades the features' repeated work (COUT / CHANNELS times per point) against divergence:
// neighbouring invocations of different sites loop over different point counts. One site per invocation
// (CHANNELS = COUT) was the slowest on lavapipe; ops::kVfeChannelsPerInvocation has the measurements.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint COUT = 16;
layout(constant_id = 1) const uint CHANNELS = 4;  // divides COUT
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Warped { float warped[]; };
layout(std430, binding = 1) readonly buffer Pairs { uvec2 pairs[]; };  // (key, point) in canonical order
layout(std430, binding = 2) readonly buffer Starts { uint site_start[]; };
layout(std430, binding = 3) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 4) readonly buffer Means { float site_mean[]; };
// The weights as uniform blocks, which lavapipe loads once for all its lanes (as in point_head.comp).
layout(std140, binding = 5) uniform W { vec4 w4[(9u * COUT) / 4u]; };  // [9][COUT]; COUT a multiple of 4
layout(std140, binding = 6) uniform Bias { vec4 bias4[COUT / 4u]; };
layout(std430, binding = 7) writeonly buffer Out { float voxel_features[]; };
layout(push_constant) uniform Push { vec4 min_voxel; uint first; uint n; } p;
#include "vfe_point.glsl"

float weight(uint j) { return w4[j / 4u][j % 4u]; }

void main() {
  const uint groups = COUT / CHANNELS;
  uint i = flat_index();
  if (i >= p.n * groups) return;
  uint site = p.first + i / groups, c0 = (i % groups) * CHANNELS;
  uint begin = site_start[site], end = site_start[site + 1u];
  float sum[CHANNELS];
  for (uint c = 0; c < CHANNELS; ++c) sum[c] = 0.0;
  for (uint j = begin; j < end; ++j) {
    float f[9];
    vfe_point_features(pairs[j].y, site, f);
    for (uint c = 0; c < CHANNELS; ++c) {
      float acc = 0.0;
      for (uint k = 0; k < 9u; ++k) acc += f[k] * weight(k * COUT + c0 + c);
      sum[c] += max(acc + bias4[(c0 + c) / 4u][(c0 + c) % 4u], 0.0);
    }
  }
  // An empty site is a row past the sites (guessed sizes): 0.
  uint row = (i / groups) * COUT + c0;
  for (uint c = 0; c < CHANNELS; ++c) voxel_features[row + c] = end > begin ? sum[c] / float(end - begin) : 0.0;
}
