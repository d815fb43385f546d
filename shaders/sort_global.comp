#version 450
#extension GL_GOOGLE_include_directive : require
// One bitonic compare-exchange step (stage k, stride j >= 1024) across chunks, in global memory.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) buffer Pairs { uvec2 pairs[]; };
layout(push_constant) uniform Push { uint k; uint j; uint half_n; } p;

bool after(uvec2 a, uvec2 b) { return a.x > b.x || (a.x == b.x && a.y > b.y); }

void main() {
  uint q = flat_index();
  if (q >= p.half_n) return;
  uint i = 2u * p.j * (q / p.j) + (q % p.j);
  uint l = i + p.j;
  bool ascending = (i & p.k) == 0u;
  uvec2 a = pairs[i], b = pairs[l];
  if (after(a, b) == ascending && a != b) {
    pairs[i] = b;
    pairs[l] = a;
  }
}
