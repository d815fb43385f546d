#version 450
#extension GL_GOOGLE_include_directive : require
// Submanifold kernel map from half the queries: a submanifold kernel is a centred box, so offset
// K - 1 - k is the negation of offset k, and site j = o + d(k) exists exactly when o = j + d(K - 1 - k).
// Each site queries the offsets up to the centre (k <= (K - 1) / 2; the centre is the site itself) and writes
// both table[o][k] = j and, when j exists, table[j][K - 1 - k] = o. Every entry of the second half has one
// writer (the site it points to), so there are no races and the table is exactly the full query's; the
// entries no site writes keep the -1 the host filled in first. Needs the whole table in one binding.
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
  const uint half_k = (K - 1u) / 2u;  // the centre offset
  uint i = flat_index();
  if (i >= p.n * (half_k + 1u)) return;
  uint o = i / (half_k + 1u);
  uint k0 = i % (half_k + 1u);
  if (site_keys[o] == NO_KEY) return;  // a row past the sites (a guessed size): its entries stay -1
  if (k0 == half_k) {
    table[o * K + k0] = int(o);
    return;
  }
  ivec4 c = neighbour_of(site_keys[o], k0);
  int j = in_grid(c, GRID) ? hash_find(key_of(c, GRID), p.mask) : -1;
  table[o * K + k0] = j;
  if (j >= 0) table[uint(j) * K + (K - 1u - k0)] = int(o);
}
