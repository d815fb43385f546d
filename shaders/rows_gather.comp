#version 450
#extension GL_GOOGLE_include_directive : require
// y[i] = x[index[i]] (C channels), a zero row where index[i] < 0.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 1) readonly buffer Index { int index[]; };
layout(std430, binding = 2) writeonly buffer Y { float y[]; };
layout(push_constant) uniform Push { uint n; uint channels; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n * p.channels) return;
  uint row = i / p.channels, c = i % p.channels;
  int src = index[row];
  y[i] = src >= 0 ? x[uint(src) * p.channels + c] : 0.0;
}
