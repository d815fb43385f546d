#version 450
#extension GL_GOOGLE_include_directive : require
// Entries of `target` past a count that only the device knows: the rows a buffer was sized for beyond the
// sites it holds (a guessed size, src/model/vulkan_network.cpp) are made inert before anything reads them.
// REPEAT = 0: target[i] = value for count <= i < size. REPEAT = 1: target[i] = target[count] for
// count < i < size (a start-offset array: the rows past the count become empty runs).
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint REPEAT = 0;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Counts { uint counts[]; };
layout(std430, binding = 1) buffer Target { uint target[]; };
layout(push_constant) uniform Push { uint size; uint count_index; uint value; } p;

void main() {
  uint i = flat_index();
  uint count = counts[p.count_index];
  if (i >= p.size || i < count || (REPEAT == 1u && i == count)) return;
  target[i] = REPEAT == 1u ? target[count] : p.value;
}
