#version 450
#extension GL_GOOGLE_include_directive : require
// y[i] = x[index[i]] (C channels), a zero row where index[i] < 0.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 1) readonly buffer Index { int index[]; };
layout(std430, binding = 2) writeonly buffer Y { float y[]; };
// X holds rows in_first .. in_first + in_count - 1: an input larger than one binding is gathered in
// windows, one pass each; the first pass also writes the zeros of rows whose index is -1.
layout(push_constant) uniform Push { uint n; uint channels; uint in_first; uint in_count; uint first_pass; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n * p.channels) return;
  uint row = i / p.channels, c = i % p.channels;
  int src = index[row];
  uint local = uint(src) - p.in_first;  // wraps below the window
  if (src >= 0 && local < p.in_count) y[i] = x[local * p.channels + c];
  else if (src < 0 && p.first_pass != 0u) y[i] = 0.0;
}
