#version 450
#extension GL_GOOGLE_include_directive : require
// y[i] = a * x[i] + y[i] + bias: the runtime's self-test kernel (upload, dispatch, spec and push constants,
// ranged bindings). `precise` keeps each operation separately rounded so the CPU twin matches bit for bit.
layout(local_size_x_id = 0) in;
#include "index.glsl"  // after the local size: glslang folds gl_WorkGroupSize where it is used
layout(constant_id = 1) const float BIAS = 0.0;

layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 1) buffer Y { float y[]; };
layout(push_constant) uniform Push { uint n; float a; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  precise float ax = p.a * x[i];
  precise float s = ax + y[i];
  precise float r = s + BIAS;
  y[i] = r;
}
