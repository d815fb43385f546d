#version 450
#extension GL_GOOGLE_include_directive : require
// y = act(x W + bias) row by row, any channel counts (the VFE's 9 -> 16, the head's 32 -> 3).
// One invocation per output value; the sum runs over input channels in order.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint CIN = 1;
layout(constant_id = 1) const uint COUT = 1;
layout(constant_id = 2) const uint EPILOGUE = 0;  // 0 none, 1 +bias, 2 +bias ReLU, 3 +bias LeakyReLU
layout(constant_id = 3) const float SLOPE = 0.01;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 1) readonly buffer W { float w[]; };  // [CIN][COUT]
layout(std430, binding = 2) readonly buffer Bias { float bias[]; };
layout(std430, binding = 3) writeonly buffer Y { float y[]; };
layout(push_constant) uniform Push { uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n * COUT) return;
  uint row = i / COUT, c = i % COUT;
  float acc = 0.0;
  for (uint ci = 0; ci < CIN; ++ci) acc += x[row * CIN + ci] * w[ci * COUT + c];
  if (EPILOGUE >= 1u) acc += bias[c];
  if (EPILOGUE == 2u) acc = max(acc, 0.0);
  if (EPILOGUE == 3u && acc < 0.0) acc *= SLOPE;
  y[i] = acc;
}
