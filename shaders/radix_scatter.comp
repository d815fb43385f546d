#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// Radix sort, pass step 2 of 2 (scatter): each pair goes to its digit's slot for this tile (the scanned
// counts), plus the pairs of that digit before it in the tile: invocations in order, each walking its
// ITEMS pairs in order. So the pass is stable, and LSD passes over all digits sort by key with equal keys
// in input order.
layout(constant_id = 0) const uint WG = 64;  // invocations per workgroup (the host picks)
layout(local_size_x_id = 0) in;
#include "flat_group.glsl"
#include "radix.glsl"

layout(std430, binding = 0) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };  // exclusive scan of the counts
layout(std430, binding = 2) readonly buffer Mine { uvec4 invocation_counts[]; };  // radix_count's
layout(std430, binding = 3) writeonly buffer Sorted { uvec2 sorted[]; };
layout(push_constant) uniform Push { uint n; uint shift; uint tiles; } p;

shared uint before[RADIX][WG];

void main() {
  uint tile = flat_group();
  if (tile >= p.tiles) return;  // uniform per workgroup
  uint lid = gl_LocalInvocationID.x;
  uint first = (tile * WG + lid) * ITEMS;
  uvec4 mine = invocation_counts[tile * WG + lid];
  [[unroll]] for (uint d = 0; d < RADIX; ++d) before[d][lid] = count_of(mine, d);
  barrier();
  if (lid < RADIX) {  // per digit, the counts of the invocations before each one, from the tile's first slot
    uint run = offsets[lid * p.tiles + tile];
    for (uint i = 0; i < WG; ++i) {
      uint c = before[lid][i];
      before[lid][i] = run;
      run += c;
    }
  }
  barrier();
  uvec4 seen = uvec4(0u);  // this invocation's pairs of each digit so far, packed as `mine`
  for (uint k = 0; k < ITEMS; ++k) {
    if (first + k >= p.n) break;
    uvec2 pair = pairs[first + k];
    uint d = digit_of(pair.x, p.shift);
    sorted[before[d][lid] + count_of(seen, d)] = pair;
    seen += count_one(d);
  }
}
