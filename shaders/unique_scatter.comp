#version 450
#extension GL_GOOGLE_include_directive : require
// From sorted pairs and the exclusive scan of their run heads: the unique keys in order, where each run
// starts (site_start, with the total valid count after the last), and each item's run (site) index.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"

layout(std430, binding = 0) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 1) readonly buffer Heads { uint heads[]; };
layout(std430, binding = 2) readonly buffer Prefix { uint prefix[]; };
layout(std430, binding = 3) writeonly buffer Keys { uint site_keys[]; };
layout(std430, binding = 4) writeonly buffer Starts { uint site_start[]; };
layout(std430, binding = 5) writeonly buffer ItemSite { int item_site[]; };
layout(push_constant) uniform Push { uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uvec2 kv = pairs[i];
  if (kv.x == NO_KEY) return;  // dropped items keep the -1 they were filled with
  uint site = prefix[i] + heads[i] - 1u;
  if (heads[i] == 1u) {
    site_keys[site] = kv.x;
    site_start[site] = i;
  }
  if (i + 1u == p.n || pairs[i + 1u].x == NO_KEY) site_start[site + 1u] = i + 1u;
  item_site[kv.y] = int(site);
}
