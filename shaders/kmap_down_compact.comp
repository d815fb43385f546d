#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling, step 2 of 3: the occupied slots of the parent-key set as (key, slot) pairs, in any order. Each
// invocation takes a run of RUN slots and claims room for all its keys with one atomic add (one per slot
// made llvmpipe's lanes queue on the counter); the sort that follows puts the pairs in key order, and keys
// are unique, so the result does not depend on the order they are written in here.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"

const uint RUN = 32;  // ops::downsample sizes the dispatch by it

layout(std430, binding = 0) readonly buffer TableKeys { uint table_keys[]; };
layout(std430, binding = 1) writeonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 2) buffer Count { uint count; };
layout(push_constant) uniform Push { uint capacity; } p;

void main() {
  uint first = flat_index() * RUN;
  if (first >= p.capacity) return;
  uint end = min(first + RUN, p.capacity), found = 0;
  for (uint slot = first; slot < end; ++slot) found += table_keys[slot] != NO_KEY ? 1u : 0u;
  if (found == 0) return;
  uint at = atomicAdd(count, found);
  for (uint slot = first; slot < end; ++slot) {
    uint key = table_keys[slot];
    if (key != NO_KEY) pairs[at++] = uvec2(key, slot);
  }
}
