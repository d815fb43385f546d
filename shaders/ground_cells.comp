#version 450
#extension GL_GOOGLE_include_directive : require
// Ground segmentation, step 4a (host_ref/ground_segmentation.h, cell_lowest): the lowest z per cell over the
// points the line fits call ground, as an atomicMin over order-preserving keys (the same in any order).
layout(local_size_x_id = 15) in;
#include "index.glsl"
#include "ground_cell.glsl"

layout(std430, binding = 0) readonly buffer Points { float xyz[]; };
layout(std430, binding = 1) readonly buffer Labels { uint label[]; };
layout(std430, binding = 2) buffer Lowest { uint lowest[]; };
layout(push_constant) uniform Push { uint n; int cells; float range, cell; } p;

uint ordered_key(float z) {
  uint u = floatBitsToUint(z);
  return (u >> 31) != 0u ? ~u : (u | 0x80000000u);
}

void main() {
  uint i = flat_index();
  if (i >= p.n || label[i] == 0u) return;
  int c = ground_cell(xyz[3u * i], xyz[3u * i + 1u], p.range, p.cell, p.cells);
  if (c >= 0) atomicMin(lowest[c], ordered_key(xyz[3u * i + 2u]));
}
