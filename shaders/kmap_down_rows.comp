#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling, step 3 of 3, first half: with the (parent key, slot) pairs in key order, output row j is the
// j-th key, and the slot that holds it learns its row.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 1) writeonly buffer OutKeys { uint out_keys[]; };
layout(std430, binding = 2) writeonly buffer SlotRows { int slot_row[]; };
layout(push_constant) uniform Push { uint n_out; } p;

void main() {
  uint j = flat_index();
  if (j >= p.n_out) return;
  uvec2 pair = pairs[j];
  out_keys[j] = pair.x;
  slot_row[pair.y] = int(j);
}
