#version 450
#extension GL_GOOGLE_include_directive : require
// Ground segmentation, step 4b (host_ref/ground_segmentation.h, refine_labels): in a cell with a ground
// band, a point is ground when its z lies in the band; elsewhere its label stands.
layout(local_size_x_id = 15) in;
#include "index.glsl"
#include "ground_cell.glsl"

layout(std430, binding = 0) readonly buffer Points { float xyz[]; };
layout(std430, binding = 1) buffer Labels { uint label[]; };
layout(std430, binding = 2) readonly buffer Bands { vec2 band[]; };
layout(push_constant) uniform Push { uint n; int cells; float range, cell; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  int c = ground_cell(xyz[3u * i], xyz[3u * i + 1u], p.range, p.cell, p.cells);
  float z = xyz[3u * i + 2u];
  if (c < 0 || isnan(band[c].x) || isnan(z) || isinf(z)) return;
  label[i] = (z >= band[c].x && z <= band[c].y) ? 1u : 0u;
}
