#version 450
#extension GL_GOOGLE_include_directive : require
// Row of each query key, or -1 when the key is absent (NO_KEY queries are absent by definition).
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Queries { uint queries[]; };
layout(std430, binding = 1) readonly buffer TableKeys { uint table_keys[]; };
layout(std430, binding = 2) readonly buffer TableRows { uint table_rows[]; };
layout(std430, binding = 3) writeonly buffer Rows { int rows[]; };
layout(push_constant) uniform Push { uint n; uint mask; } p;
#include "hash.glsl"

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  uint key = queries[i];
  rows[i] = key == NO_KEY ? -1 : hash_find(key, p.mask);
}
