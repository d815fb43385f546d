#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// The point head in one pass (docs/model.md §5), one invocation per pc0 point: the point's 16 VFE features,
// its voxel's 16 network features, Linear(32, 32) + ReLU and Linear(32, 3), without the per-point rows in
// between. Every sum runs over its inputs in order, as vfe_features -> rows_linear -> rows_gather ->
// rows_concat -> rows_linear -> rows_linear do, so the two give the same floats. The weights are read at
// addresses every invocation shares (on lavapipe, as a storage buffer, that measured faster than staging
// them in shared memory: 128-135 against 144-160 ms, bench BM_PointHeadVulkan/0). Fixed-count inner loops
// are unrolled so x[] is indexed by constants and stays in registers.
// Row i of the outputs is point first + i, so the host can bind them in ranges.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint KEEP = 0;  // 1: also write the point features and the hidden rows
const uint VFE_W = 0u, VFE_B = 144u, W1 = 160u, B1 = 1184u, W2 = 1216u, B2 = 1312u, WEIGHTS = 1315u;
const uint WEIGHT_VEC4S = (WEIGHTS + 3u) / 4u;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Warped { float warped[]; };
layout(std430, binding = 1) readonly buffer PointSite { int point_site[]; };
layout(std430, binding = 2) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 3) readonly buffer Means { float site_mean[]; };
layout(std430, binding = 4) readonly buffer VoxelFeatures { float voxel_features[]; };  // 16 per site
// ops/point_head.cpp: pack_head_weights. A uniform block, not a storage buffer: every invocation reads the
// same weight at the same time, which lavapipe then loads once for all its lanes instead of once per lane
// (BM_PointHeadVulkan/0, 104 k points: 137-146 ms as a storage buffer, 52-60 ms so), as a GPU's constant
// cache serves it.
layout(std140, binding = 5) uniform Weights { vec4 weights[WEIGHT_VEC4S]; };
layout(std430, binding = 6) writeonly buffer Residual { float residual[]; };            // 3 per point
layout(std430, binding = 7) writeonly buffer Site { int site_of_point[]; };
layout(std430, binding = 8) writeonly buffer PointFeatures { float point_features[]; };  // 16 per point
layout(std430, binding = 9) writeonly buffer Hidden { float hidden[]; };                 // 32 per point
// n_sites: the voxel feature rows; a site past them (a guessed size that was too small) reads none.
layout(push_constant) uniform Push { vec4 min_voxel; uint first; uint n; uint n_sites; } p;
#include "vfe_point.glsl"

float w(uint j) { return weights[j / 4u][j % 4u]; }

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint point = p.first + i;
  int s = point_site[point];
  if (s >= int(p.n_sites)) s = -1;
  float f[9];
  [[unroll]] for (uint k = 0u; k < 9u; ++k) f[k] = 0.0;
  if (s >= 0) vfe_point_features(point, uint(s), f);
  float x[32];  // [voxel feature | point feature]
  [[unroll]] for (uint c = 0u; c < 16u; ++c) {
    x[c] = s >= 0 ? voxel_features[16u * uint(s) + c] : 0.0;
    float acc = 0.0;
    [[unroll]] for (uint k = 0u; k < 9u; ++k) acc += f[k] * w(VFE_W + 16u * k + c);
    x[16u + c] = max(acc + w(VFE_B + c), 0.0);
    if (KEEP == 1u) point_features[16u * i + c] = x[16u + c];
  }
  float r[3] = float[3](0.0, 0.0, 0.0);
  for (uint c = 0u; c < 32u; ++c) {
    float acc = 0.0;
    [[unroll]] for (uint k = 0u; k < 32u; ++k) acc += x[k] * w(W1 + 32u * k + c);
    float h = max(acc + w(B1 + c), 0.0);
    if (KEEP == 1u) hidden[32u * i + c] = h;
    [[unroll]] for (uint j = 0u; j < 3u; ++j) r[j] += h * w(W2 + 3u * c + j);
  }
  [[unroll]] for (uint j = 0u; j < 3u; ++j) residual[3u * i + j] = r[j] + w(B2 + j);
  site_of_point[i] = s;
}
