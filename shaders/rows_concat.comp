#version 450
#extension GL_GOOGLE_include_directive : require
// y = [a | b] row by row. Only where a concatenation cannot be avoided (the convs never need it).
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer A { float a[]; };
layout(std430, binding = 1) readonly buffer B { float b[]; };
layout(std430, binding = 2) writeonly buffer Y { float y[]; };
layout(push_constant) uniform Push { uint n; uint ca; uint cb; } p;

void main() {
  uint c_all = p.ca + p.cb;
  uint i = flat_index();
  if (i >= p.n * c_all) return;
  uint row = i / c_all, c = i % c_all;
  y[i] = c < p.ca ? a[row * p.ca + c] : b[row * p.cb + (c - p.ca)];
}
