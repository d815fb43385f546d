#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling, step 3 of 3, second half, in place: each input site's slot (written by kmap_down_insert.comp)
// becomes its output row, read through the slot its parent holds; -1 (parent beyond the output grid) stays.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) buffer Parents { int parent[]; };
layout(std430, binding = 1) readonly buffer SlotRows { int slot_row[]; };
layout(push_constant) uniform Push { uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  int slot = parent[i];
  if (slot >= 0) parent[i] = slot_row[slot];
}
