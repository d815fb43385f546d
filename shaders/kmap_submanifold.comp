#version 450
#extension GL_GOOGLE_include_directive : require
// Submanifold kernel map: table[o * K + k] = row of site o + r(k) - kernel/2, or -1. Offsets are row-major
// over the kernel dims, t fastest (docs/model.md §4).
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 1) readonly buffer TableKeys { uint table_keys[]; };
layout(std430, binding = 2) readonly buffer TableRows { uint table_rows[]; };
layout(std430, binding = 3) writeonly buffer Map { int table[]; };
layout(push_constant) uniform Push { uvec4 grid; ivec4 kernel; uint n; uint K; uint mask; } p;
#include "hash.glsl"

void main() {
  uint i = flat_index();
  if (i >= p.n * p.K) return;
  uint o = i / p.K;
  int k = int(i % p.K);
  ivec4 r;
  r.w = k % p.kernel.w; k /= p.kernel.w;
  r.z = k % p.kernel.z; k /= p.kernel.z;
  r.y = k % p.kernel.y;
  r.x = k / p.kernel.y;
  uint key = site_keys[o];
  ivec4 c = coord_of(key, p.grid) + r - p.kernel / 2;
  table[i] = key != NO_KEY && in_grid(c, p.grid) ? hash_find(key_of(c, p.grid), p.mask) : -1;  // NO_KEY: a row past the sites
}
