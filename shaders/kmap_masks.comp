#version 450
#extension GL_GOOGLE_include_directive : require
// Per output row of a kernel map, the mask of the offsets first .. first + count - 1 it reads through
// (bit j: offset first + j names an input row), paired with the row for the sort that orders a tiled
// conv's rows (CPU twin: ref::offset_mask).
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Map { int table[]; };
layout(std430, binding = 1) writeonly buffer Pairs { uvec2 pairs[]; };
// Rows at or past live_counts[live_index] are padding (a site set at a guessed size): their key is bit
// `count`, above every mask, so the sort puts them last and a conv that stops at the live count never
// visits them. live_index 0xFFFFFFFF: every row is live (the binding is not read).
layout(std430, binding = 2) readonly buffer Live { uint live_counts[]; };
layout(push_constant) uniform Push { uint n; uint K; uint first; uint count; uint live_index; } p;

void main() {
  uint o = flat_index();
  if (o >= p.n) return;
  if (p.live_index != 0xFFFFFFFFu && o >= live_counts[p.live_index]) {
    pairs[o] = uvec2(1u << p.count, o);
    return;
  }
  uint mask = 0u;
  for (uint j = 0u; j < p.count; ++j)
    if (table[o * p.K + p.first + j] >= 0) mask |= 1u << j;
  pairs[o] = uvec2(mask, o);
}
