#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling map, out -> in: table[parent(i) * K + r(i)] = i. Each (output, offset) has at most one input.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Parents { int parent[]; };
layout(std430, binding = 1) readonly buffer Offsets { int offsets[]; };
layout(std430, binding = 2) writeonly buffer Map { int table[]; };
// Map holds output rows out_first .. out_first + out_count - 1: the host scatters into a map larger than
// one binding in windows of rows, one pass each.
layout(push_constant) uniform Push { uint n; uint K; uint out_first; uint out_count; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n || parent[i] < 0) return;
  uint row = uint(parent[i]) - p.out_first;  // wraps below the window
  if (row < p.out_count) table[row * p.K + uint(offsets[i])] = int(i);
}
