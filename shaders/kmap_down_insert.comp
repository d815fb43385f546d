#version 450
#extension GL_GOOGLE_include_directive : require
// Pooling through a hash set of parent keys (ops::downsample's path for coarse grids too large for a
// bitmap), step 1: each site's parent key goes into the open-addressing set, and the site keeps the slot
// its parent holds (-1 beyond the output grid) and its offset index. Which slot a parent gets depends on
// which insert wins a race; nothing downstream depends on the slots, only on the keys.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 1) buffer TableKeys { uint table_keys[]; };
layout(std430, binding = 2) writeonly buffer Parents { int slots[]; };  // kmap_down_parent.comp makes them rows
layout(std430, binding = 3) writeonly buffer Offsets { int offsets[]; };
layout(push_constant) uniform Push { uint n; uint mask; } p;
#include "hash_key.glsl"
#include "pool_parent.glsl"

int insert_parent(uint key) {
  uint slot = hash_key(key) & p.mask;
  for (uint probe = 0; probe <= p.mask; ++probe) {
    // A plain read first: most sites find their parent already there (up to |s| children share it).
    uint seen = table_keys[slot];
    if (seen == NO_KEY) seen = atomicCompSwap(table_keys[slot], NO_KEY, key);
    if (seen == NO_KEY || seen == key) return int(slot);
    slot = (slot + 1u) & p.mask;
  }
  return -1;  // not reached: the set has more slots than there are sites
}

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  int offset;
  uint key = pool_parent(site_keys[i], offset);
  offsets[i] = offset;
  slots[i] = key == NO_KEY ? -1 : insert_parent(key);
}
