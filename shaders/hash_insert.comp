#version 450
#extension GL_GOOGLE_include_directive : require
// Inserts key -> row into the open-addressing table; a duplicate key keeps the smallest row, so the
// table's contents do not depend on which invocation wins a race.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint keys[]; };
layout(std430, binding = 1) buffer TableKeys { uint table_keys[]; };
layout(std430, binding = 2) buffer TableRows { uint table_rows[]; };
layout(push_constant) uniform Push { uint n; uint mask; } p;
#include "hash.glsl"

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint key = keys[i];
  if (key == NO_KEY) return;
  uint slot = hash_key(key) & p.mask;
  for (uint probe = 0; probe <= p.mask; ++probe) {
    uint prev = atomicCompSwap(table_keys[slot], NO_KEY, key);
    if (prev == NO_KEY || prev == key) {
      atomicMin(table_rows[slot], i);
      return;
    }
    slot = (slot + 1u) & p.mask;
  }
}
