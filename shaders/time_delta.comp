#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// DeltaFlow's delta, step 2 (host_ref/time_delta.h is the definition): one invocation per 3D site sums
// c_k * (f_pc1 - f_k) over the frames in k order, a frame without a site adding a zero row. `precise`
// keeps every product and sum rounded on its own, as the definition's, so the bits agree.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint CHANNELS = 16;
layout(constant_id = 1) const uint FRAMES = 5;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Keys { uint keys[]; };  // the 4D sites'
layout(std430, binding = 1) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 2) readonly buffer Starts { uint run_start[]; };
layout(std430, binding = 3) readonly buffer Rows { float rows[]; };
layout(std430, binding = 4) readonly buffer Coefficients { float coefficient[]; };  // FRAMES - 1
layout(std430, binding = 5) writeonly buffer Delta { float delta[]; };
layout(std430, binding = 6) readonly buffer Count { uint run_count[]; };

void main() {
  uint site = flat_index();
  if (site >= run_count[0]) return;
  int frame_row[FRAMES];
  [[unroll]] for (uint t = 0u; t < FRAMES; ++t) frame_row[t] = -1;
  for (uint j = run_start[site]; j < run_start[site + 1u]; ++j) {
    uint i = pairs[j].y;
    frame_row[keys[i] % FRAMES] = int(i);
  }
  int last = frame_row[FRAMES - 1u];
  for (uint c = 0u; c < CHANNELS; ++c) {
    float f1 = last >= 0 ? rows[uint(last) * CHANNELS + c] : 0.0;
    precise float sum = 0.0;
    [[unroll]] for (uint k = 0u; k + 1u < FRAMES; ++k) {
      int r = frame_row[FRAMES - 2u - k];
      precise float diff = f1 - (r >= 0 ? rows[uint(r) * CHANNELS + c] : 0.0);
      precise float term = coefficient[k] * diff;
      sum = sum + term;
    }
    delta[site * CHANNELS + c] = sum;
  }
}
