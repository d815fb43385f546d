#version 450
#extension GL_GOOGLE_include_directive : require
// Linear keys of integer coordinates (x, y, z, t). A coordinate outside the grid is an error the host
// reports: status[0] counts them, status[1] holds the first offending index.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"
#include "keys.glsl"

layout(std430, binding = 0) readonly buffer Coords { ivec4 coords[]; };
layout(std430, binding = 1) writeonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 2) buffer Status { uint status[]; };
layout(push_constant) uniform Push { uvec4 grid; uint n; } p;

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  ivec4 c = coords[i];
  if (!in_grid(c, p.grid)) {
    atomicAdd(status[0], 1u);
    atomicMin(status[1], i);
    pairs[i] = uvec2(NO_KEY, i);
    return;
  }
  pairs[i] = uvec2(key_of(c, p.grid), i);
}
