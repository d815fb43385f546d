#version 450
#extension GL_GOOGLE_include_directive : require
// Over sorted (key, item) pairs: 1 where a run of equal valid keys starts, else 0.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"

layout(std430, binding = 0) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 1) writeonly buffer Heads { uint heads[]; };
layout(push_constant) uniform Push { uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint key = pairs[i].x;
  heads[i] = (key != NO_KEY && (i == 0u || pairs[i - 1u].x != key)) ? 1u : 0u;
}
