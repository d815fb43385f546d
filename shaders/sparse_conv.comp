#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// Sparse convolution, gather -> GEMM -> write, output-stationary (docs/principles.md principle 5): each invocation
// owns ROWS output rows x 4 COL4 output channels in registers (ROWS, COL4, the layout and the workgroup's
// shape are the tuner's to choose: ops::ConvVariant), gathers its rows' inputs through the dense
// kernel map for each offset k in order, and multiplies by W[k]. In the classic layout invocations along x
// share the same input rows (cache reuse); in the row-lanes one a workgroup shares the same W addresses.
// No shared memory, no barriers, no atomics: the result is deterministic.
// ACCUMULATE continues sums already in y, which is how y = sum_j conv(x_j, W_j) is computed over a
// concatenation without building it. The epilogue (bias, ReLU / LeakyReLU) runs on the last term only.
// X holds input rows in_first .. in_first + in_count - 1: when the input is larger than one binding may
// be, the host runs one pass per window of rows (accumulating) and each pass skips map entries outside it.
// W holds offsets from w_first on; a pass reads offsets k_first .. k_first + k_count - 1 (all K unless
// the weights exceed one binding, or the offsets are walked in groups); passes over successive offsets
// continue each output's sum in the same order, so the split changes no bit.
// ORDERED visits output rows in the order of Order (ops/conv_order.h: rows sorted by the offsets they
// read, so that the rows of an invocation skip the same offsets); it changes which rows share an
// invocation, not any row's sum.
#define HALF_STORAGE 0
#include "sparse_conv_body.glsl"
