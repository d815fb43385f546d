#version 450
#extension GL_GOOGLE_include_directive : require
// Submanifold kernel map from half the queries: a submanifold kernel is a centred box, so offset
// K - 1 - k is the negation of offset k, and site j = o + d(k) exists exactly when o = j + d(K - 1 - k).
// Each site queries the offsets up to the centre (k <= (K - 1) / 2; the centre is the site itself) and writes
// both table[o][k] = j and, when j exists, table[j][K - 1 - k] = o. Every entry of the second half has one
// writer (the site it points to), so there are no races and the table is exactly the full query's; the
// entries no site writes keep the -1 the host filled in first. Needs the whole table in one binding.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
// The kernel's extent, as constants: the offset decomposition then divides by constants, which compile
// to multiplies, where a division by a pushed value is a per-lane loop on lavapipe (no vector divide).
layout(constant_id = 0) const int KX = 3;
layout(constant_id = 1) const int KY = 3;
layout(constant_id = 2) const int KZ = 3;
layout(constant_id = 3) const int KW = 1;
layout(constant_id = 4) const uint GX = 1;  // the grid, likewise (its coordinates decode a key)
layout(constant_id = 5) const uint GY = 1;
layout(constant_id = 6) const uint GZ = 1;
layout(constant_id = 7) const uint GW = 1;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 1) readonly buffer TableKeys { uint table_keys[]; };
layout(std430, binding = 2) readonly buffer TableRows { uint table_rows[]; };
layout(std430, binding = 3) writeonly buffer Map { int table[]; };
layout(push_constant) uniform Push { uvec4 grid; ivec4 kernel; uint n; uint K; uint mask; } p;
#include "hash.glsl"

void main() {
  const uint K = uint(KX * KY * KZ * KW);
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
  uint k = k0;  // unsigned: a division by a constant is then a multiply and a shift
  uvec4 r;
  r.w = k % uint(KW); k /= uint(KW);
  r.z = k % uint(KZ); k /= uint(KZ);
  r.y = k % uint(KY);
  r.x = k / uint(KY);
  const uvec4 grid = uvec4(GX, GY, GZ, GW);
  ivec4 c = coord_of(site_keys[o], grid) + ivec4(r) - ivec4(KX, KY, KZ, KW) / 2;
  int j = in_grid(c, grid) ? hash_find(key_of(c, grid), p.mask) : -1;
  table[o * K + k0] = j;
  if (j >= 0) table[uint(j) * K + (K - 1u - k0)] = int(o);
}
