#version 450
#extension GL_GOOGLE_include_directive : require
// Submanifold kernel map: table[o * K + k] = row of site o + r(k) - kernel/2, or -1 (offsets:
// common/submanifold_offset.glsl), one invocation per entry: the path for tables larger than one binding.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 1) readonly buffer TableKeys { uint table_keys[]; };
layout(std430, binding = 2) readonly buffer TableRows { uint table_rows[]; };
layout(std430, binding = 3) writeonly buffer Map { int table[]; };
layout(push_constant) uniform Push { uint n; uint mask; } p;
#include "hash.glsl"
#include "submanifold_offset.glsl"

void main() {
  uint i = flat_index();
  if (i >= p.n * K) return;
  uint key = site_keys[i / K];
  ivec4 c = neighbour_of(key, i % K);
  table[i] = key != NO_KEY && in_grid(c, GRID) ? hash_find(key_of(c, GRID), p.mask) : -1;  // NO_KEY: a row past the sites
}
