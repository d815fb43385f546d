#version 450
#extension GL_GOOGLE_include_directive : require
// Exclusive scan of uint32, second pass of reduce-then-scan: each workgroup scans its block of
// ITEMS * WG values (ITEMS consecutive ones per invocation) from the block's offset, the scanned block
// totals of scan_reduce; a scan of one block has no offsets and writes the total instead. Integer
// additions: the result is exact whatever the order.
layout(local_size_x_id = 15) in;            // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 15) const uint WG = 256;  // the same specialization constant, for the shared array
#include "flat_group.glsl"
#include "scan_items.glsl"

layout(std430, binding = 0) readonly buffer In { uint values[]; };
layout(std430, binding = 1) writeonly buffer Out { uint prefix[]; };
layout(std430, binding = 2) readonly buffer Offsets { uint block_offsets[]; };
layout(std430, binding = 3) writeonly buffer Total { uint total[]; };
// one_block: no offsets to add (binding 2 is not read); the block's total goes to total[total_at].
layout(push_constant) uniform Push { uint n; uint blocks; uint one_block; uint total_at; } p;

shared uint partial[WG];

void main() {
  uint block = flat_group();
  if (block >= p.blocks) return;  // uniform per workgroup
  uint lid = gl_LocalInvocationID.x;
  uint base = block * (SCAN_ITEMS * WG) + lid * SCAN_ITEMS;
  uint own = 0;
  for (uint j = 0; j < SCAN_ITEMS; ++j) own += base + j < p.n ? values[base + j] : 0u;
  partial[lid] = own;
  barrier();
  for (uint off = 1; off < WG; off <<= 1) {  // Hillis-Steele inclusive scan of the WG partials
    uint add = lid >= off ? partial[lid - off] : 0u;
    barrier();
    partial[lid] += add;
    barrier();
  }
  uint run = (p.one_block != 0u ? 0u : block_offsets[block]) + partial[lid] - own;
  for (uint j = 0; j < SCAN_ITEMS; ++j) {
    if (base + j >= p.n) break;
    uint v = values[base + j];
    prefix[base + j] = run;
    run += v;
  }
  if (p.one_block != 0u && lid == WG - 1u) total[p.total_at] = partial[WG - 1u];
}
