#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// A 1x1x1x1 conv over the concatenation of 2 to 4 inputs in one dispatch: y = sum_t x_t W_t (+ bias,
// activation), each output row reading row o of every input. sparse_conv.comp computes the same term by
// term, each pass reading back the sums the last one wrote; here they stay in registers. The terms, and
// within a term the input channels, are taken in the same order with the same operations, so the result
// is that of the passes bit for bit (ConvTermsTest). The layout constants (ROWS, COL4, ROW_LANES and the
// workgroup shape) are sparse_conv.comp's, from the same ops::ConvVariant.
layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(constant_id = 2) const uint TERMS = 2;       // 2 .. 4
layout(constant_id = 3) const uint COUT = 16;       // a multiple of 8
layout(constant_id = 4) const uint CIN0 = 16;       // each a multiple of 4; past TERMS unused
layout(constant_id = 5) const uint CIN1 = 16;
layout(constant_id = 6) const uint CIN2 = 16;
layout(constant_id = 7) const uint CIN3 = 16;
layout(constant_id = 8) const uint EPILOGUE = 0;    // 0 raw sums, 1 +bias, 2 +bias ReLU, 3 +bias LeakyReLU
layout(constant_id = 9) const float SLOPE = 0.01;
layout(constant_id = 10) const uint ROWS = 16;
layout(constant_id = 13) const uint COL4 = 2;
layout(constant_id = 14) const uint ROW_LANES = 0;
const uint C4 = COUT / 4u;
const uint ACC = ROWS * COL4;

layout(std430, binding = 0) readonly buffer X0 { vec4 x0[]; };
layout(std430, binding = 1) readonly buffer X1 { vec4 x1[]; };
layout(std430, binding = 2) readonly buffer X2 { vec4 x2[]; };
layout(std430, binding = 3) readonly buffer X3 { vec4 x3[]; };
layout(std430, binding = 4) readonly buffer W0 { vec4 w0[]; };  // [CIN0][COUT / 4]
layout(std430, binding = 5) readonly buffer W1 { vec4 w1[]; };
layout(std430, binding = 6) readonly buffer W2 { vec4 w2[]; };
layout(std430, binding = 7) readonly buffer W3 { vec4 w3[]; };
layout(std430, binding = 8) readonly buffer Bias { vec4 bias[]; };
layout(std430, binding = 9) writeonly buffer Y { vec4 y[]; };  // [n_out][COUT / 4]
layout(std430, binding = 10) readonly buffer Live { uint live_counts[]; };
layout(push_constant) uniform Push { uint n_out; uint row_base; uint live_index; } p;

#include "conv_epilogue.glsl"

// One term's products added to the sums, channels in order, as sparse_conv.comp's CIN % 4 == 0 loop.
// A macro, not a function: GLSL cannot pass a buffer. Every loop over the accumulators is unrolled
// explicitly: one Mesa left rolled (64 iterations) indexes them by a loop counter, and they go to memory
// (3 x 64 -> 64 took 5x as long).
#define ADD_TERM(XB, WB, CINT)                                                              \
  [[dont_unroll]] for (uint ci = 0; ci < CINT; ci += 4u) {                                  \
    vec4 xs[ROWS];                                                                          \
    [[unroll]] for (uint r = 0; r < ROWS; ++r) xs[r] = valid[r] ? XB[(rows[r] * CINT + ci) / 4u] : vec4(0.0); \
    [[dont_unroll]] for (uint q = 0; q < 4u; ++q) {                                         \
      vec4 wv[COL4];                                                                        \
      [[unroll]] for (uint j = 0; j < COL4; ++j) wv[j] = WB[(ci + q) * C4 + c4 + j];        \
      [[unroll]] for (uint r = 0; r < ROWS; ++r)                                            \
        [[unroll]] for (uint j = 0; j < COL4; ++j) acc[r * COL4 + j] += xs[r][q] * wv[j];   \
    }                                                                                       \
  }

void main() {
  uint col_block = ROW_LANES == 1u ? gl_WorkGroupID.y : gl_GlobalInvocationID.x;
  uint row0 = (ROW_LANES == 1u ? gl_GlobalInvocationID.x : gl_GlobalInvocationID.y) * ROWS;
  uint n_rows = live_rows();
  if (col_block * COL4 >= C4 || row0 >= n_rows) return;
  uint c4 = col_block * COL4;

  uint rows[ROWS];
  bool valid[ROWS];
  [[unroll]] for (uint r = 0; r < ROWS; ++r) {
    valid[r] = row0 + r < n_rows;
    rows[r] = valid[r] ? row0 + r : 0u;
  }
  vec4 acc[ACC];
  [[unroll]] for (uint i = 0; i < ACC; ++i) acc[i] = vec4(0.0);
  ADD_TERM(x0, w0, CIN0)
  ADD_TERM(x1, w1, CIN1)
  if (TERMS > 2u) { ADD_TERM(x2, w2, CIN2) }
  if (TERMS > 3u) { ADD_TERM(x3, w3, CIN3) }

  [[unroll]] for (uint r = 0; r < ROWS; ++r)
    if (valid[r]) [[unroll]] for (uint j = 0; j < COL4; ++j) y[rows[r] * C4 + c4 + j] = finish(acc[r * COL4 + j], c4 + j);
}
