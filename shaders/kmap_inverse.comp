#version 450
#extension GL_GOOGLE_include_directive : require
// Inverse-conv map on the pooling's input sites: row i reads its parent through offset r(i) only.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Parents { int parent[]; };
layout(std430, binding = 1) readonly buffer Offsets { int offsets[]; };
layout(std430, binding = 2) writeonly buffer Map { int table[]; };
layout(push_constant) uniform Push { uint n; uint K; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n * p.K) return;
  uint row = i / p.K;
  int k = int(i % p.K);
  table[i] = (k == offsets[row] && parent[row] >= 0) ? parent[row] : -1;
}
