#version 450
#extension GL_GOOGLE_include_directive : require
// Ground segmentation, step 3 (host_ref/ground_segmentation.h): a point is ground when it has a bin and
// lies at or below that bin's limit (its ground line plus the threshold). One uint per point, 0 or 1.
layout(local_size_x_id = 15) in;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Points { float xyz[]; };
layout(std430, binding = 1) readonly buffer BinOfPoint { int bin_of_point[]; };
layout(std430, binding = 2) readonly buffer Limits { float limit[]; };
layout(std430, binding = 3) writeonly buffer Ground { uint ground[]; };
layout(push_constant) uniform Push { uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  int b = bin_of_point[i];
  ground[i] = (b >= 0 && xyz[3u * i + 2u] <= limit[b]) ? 1u : 0u;
}
