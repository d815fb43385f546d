#version 450
#extension GL_GOOGLE_include_directive : require
// Bitmap pooling, step 4, in place: each site's parent key becomes its output row, the parent's rank among
// the set bits (its group's first row plus the set bits before it in the group); NO_KEY becomes -1. The
// site count is read on the device, as in kmap_down_mark.comp. Where the host has sized the map already
// (MAP_K > 0), the site also writes its map entry, table[row * K + offset] = site, as kmap_down_table.comp
// would in a pass of its own over the parents.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint MAP_K = 0u;  // 0: no table (bindings 4 and 5 are not used)
#include "index.glsl"
#include "keys.glsl"
#include "pool_bitmap.glsl"

layout(std430, binding = 0) buffer Parents { uint parent[]; };
layout(std430, binding = 1) readonly buffer Bitmap { uint bitmap[]; };
layout(std430, binding = 2) readonly buffer FirstRows { uint first_row[]; };
layout(std430, binding = 3) readonly buffer Counts { uint counts[]; };
layout(std430, binding = 4) readonly buffer Offsets { int offsets[]; };
layout(std430, binding = 5) writeonly buffer Map { int table[]; };
// out_limit: the coarse level's rows (a guessed size, and the table's rows); a parent past them (the guess
// was too small) is dropped, so no map points outside the buffers it was sized for.
layout(push_constant) uniform Push { uint level; uint out_limit; } p;
#include "bitmap_rank.glsl"

void main() {
  uint i = flat_index();
  if (i >= counts[p.level]) return;
  uint key = parent[i];
  if (key == NO_KEY) return;  // already -1 as an int
  uint row = bitmap_rank(key);
  if (row >= p.out_limit) {
    parent[i] = NO_KEY;
    return;
  }
  parent[i] = row;
  if (MAP_K != 0u) table[row * MAP_K + uint(offsets[i])] = int(i);
}
