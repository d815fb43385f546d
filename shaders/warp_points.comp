#version 450
#extension GL_GOOGLE_include_directive : require
// Warps one frame's points into the reference ego frame: x' = ((r00*x + r01*y) + r02*z) + t0, every
// operation separately rounded (`precise` forbids fused multiply-add) so the CPU matches bit for bit.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Points { float points[]; };
layout(std430, binding = 1) writeonly buffer Warped { float warped[]; };
layout(push_constant) uniform Push { vec4 row[3]; uint base; uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint at = 3u * (p.base + i);
  float x = points[at], y = points[at + 1u], z = points[at + 2u];
  for (int r = 0; r < 3; ++r) {
    precise float a = p.row[r].x * x;
    precise float b = p.row[r].y * y;
    precise float s = a + b;
    precise float c = p.row[r].z * z;
    precise float s2 = s + c;
    precise float w = s2 + p.row[r].w;
    warped[at + uint(r)] = w;
  }
}
