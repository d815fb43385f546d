// The body of sparse_conv.comp and sparse_conv_f16.comp (HALF_STORAGE 1): see sparse_conv.comp.
layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(constant_id = 2) const uint CIN = 16;
layout(constant_id = 3) const uint COUT = 16;       // a multiple of 8
layout(constant_id = 4) const uint K = 1;
layout(constant_id = 5) const uint IDENTITY = 0;    // 1: no map, output row o reads input row o
layout(constant_id = 6) const uint ACCUMULATE = 0;  // 1: start from y
layout(constant_id = 7) const uint EPILOGUE = 0;    // 0 raw sums, 1 +bias, 2 +bias ReLU, 3 +bias LeakyReLU
layout(constant_id = 8) const float SLOPE = 0.01;
layout(constant_id = 9) const uint ORDERED = 0;     // 1: invocation rows come from Order
layout(constant_id = 10) const uint ROWS = 16;      // output rows per invocation (ops::ConvVariant)
// vec4 columns per invocation (ops::ConvVariant::cols / 4), and which workgroup axis the rows take. With
// ROW_LANES 0 invocations along x take neighbouring 8-column blocks and y the row groups; with 1, x takes
// the row groups and the workgroup's y its column block, so every invocation of a workgroup reads the
// same W address (a uniform load) and a full x extent is there to fill SIMD lanes (lavapipe vectorises
// along x only: a workgroup 2 or 4 wide leaves lanes idle).
layout(constant_id = 13) const uint COL4 = 2;
layout(constant_id = 14) const uint ROW_LANES = 0;
// 1: workgroups take their row groups spread over the range (spread_groups.glsl); 0: in order.
layout(constant_id = 15) const uint SPREAD_GROUPS = 0;
const uint C4 = COUT / 4u;
const uint ACC = ROWS * COL4;

layout(std430, binding = 1) readonly buffer Map { int table[]; };
layout(std430, binding = 3) readonly buffer Bias { vec4 bias[]; };
layout(std430, binding = 5) readonly buffer Order { uvec2 order[]; };  // (mask, output row), visiting order
#if HALF_STORAGE
// float16 storage, float32 arithmetic: W is float16; X and Y are float16 or float32 per binding (HALF_X,
// HALF_Y), viewed through aliased declarations of one binding. Partial sums of a conv computed in several
// passes stay float32: they come from Partial (binding 6), which the host binds to a float32 buffer.
layout(constant_id = 11) const uint HALF_X = 1;
layout(constant_id = 12) const uint HALF_Y = 1;
layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 0) readonly buffer X16 { float16_t x16[]; };
layout(std430, binding = 0) readonly buffer X4 { vec4 x4[]; };
layout(std430, binding = 0) readonly buffer X16x4 { f16vec4 x16x4[]; };
layout(std430, binding = 2) readonly buffer W { f16vec4 w[]; };  // [K][CIN][COUT / 4]
layout(std430, binding = 4) writeonly buffer Y { vec4 y[]; };    // [n_out][COUT / 4]
layout(std430, binding = 4) writeonly buffer Y16 { f16vec4 y16[]; };
layout(std430, binding = 6) readonly buffer Partial { vec4 partial[]; };
float load_x(uint i) { return HALF_X == 1u ? float(x16[i]) : x[i]; }
vec4 load_x4(uint i) { return HALF_X == 1u ? vec4(x16x4[i]) : x4[i]; }
vec4 load_w(uint i) { return vec4(w[i]); }
vec4 load_partial(uint i) { return partial[i]; }
void store_y(uint i, vec4 v) {
  if (HALF_Y == 1u) y16[i] = f16vec4(v);
  else y[i] = v;
}
#else
layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 2) readonly buffer W { vec4 w[]; };  // [K][CIN][COUT / 4]
layout(std430, binding = 4) buffer Y { vec4 y[]; };          // [n_out][COUT / 4]
layout(std430, binding = 0) readonly buffer X4 { vec4 x4[]; };
float load_x(uint i) { return x[i]; }
vec4 load_x4(uint i) { return x4[i]; }
vec4 load_w(uint i) { return w[i]; }
vec4 load_partial(uint i) { return y[i]; }
void store_y(uint i, vec4 v) { y[i] = v; }
#endif
// Output rows (in visiting order) at or past live_counts[live_index] - row_base are padding, rows of a
// site set held at a guessed size (ordered walks put them last: kmap_masks.comp), and are not visited.
// live_index 0xFFFFFFFF: every row is live (Live is bound but not read).
#if HALF_STORAGE
layout(std430, binding = 7) readonly buffer Live { uint live_counts[]; };
#else
layout(std430, binding = 6) readonly buffer Live { uint live_counts[]; };
#endif
layout(push_constant) uniform Push { uint n_out; uint in_first; uint in_count; uint k_first; uint k_count; uint w_first;
                                     uint group_first; uint row_base; uint live_index; } p;

#include "conv_epilogue.glsl"
#include "spread_groups.glsl"

// The first output row (in visiting order) of this invocation.
uint first_row() {
  uint along = ROW_LANES == 1u ? gl_WorkGroupID.x : gl_WorkGroupID.y;
  uint groups = ROW_LANES == 1u ? gl_NumWorkGroups.x : gl_NumWorkGroups.y;
  uint size = ROW_LANES == 1u ? gl_WorkGroupSize.x : gl_WorkGroupSize.y;
  uint local = ROW_LANES == 1u ? gl_LocalInvocationID.x : gl_LocalInvocationID.y;
  uint group = SPREAD_GROUPS == 1u ? spread_group(along, groups) : along;
  return (group * size + local) * ROWS;
}

void main() {
  uint col_block = ROW_LANES == 1u ? gl_WorkGroupID.y : gl_GlobalInvocationID.x;
  uint row0 = first_row();
  uint n_rows = live_rows();
  if (col_block * COL4 >= C4 || row0 >= n_rows) return;
  uint c4 = col_block * COL4;

  const uint NONE = 0xFFFFFFFFu;
  uint rows[ROWS];   // output row of each accumulator, NONE past the end
  uint masks[ROWS];  // ORDERED: the offsets of the group (bit k - group_first) each row reads
  uint tile_mask = 0u;
  for (uint r = 0; r < ROWS; ++r) {
    uint i = row0 + r;
    uvec2 entry = ORDERED == 1u && i < n_rows ? order[i] : uvec2(0u, i);
    rows[r] = i >= n_rows ? NONE : entry.y;
    masks[r] = entry.x;
    tile_mask |= entry.x;
  }

  vec4 acc[ACC];  // acc[r * COL4 + j]: row r, columns 4 (c4 + j) ..
  for (uint r = 0; r < ROWS; ++r) {
    uint o = rows[r];
    bool live = ACCUMULATE == 1u && o != NONE;
    for (uint j = 0; j < COL4; ++j) acc[r * COL4 + j] = live ? load_partial(o * C4 + c4 + j) : vec4(0.0);
  }

  for (uint kk = 0; kk < p.k_count; ++kk) {
    uint k = p.k_first + kk;
    uint bit = 1u << (k - p.group_first);
    if (ORDERED == 1u && (tile_mask & bit) == 0u) continue;  // no table reads for an offset nobody reads
    uint base[ROWS];
    bool valid[ROWS];
    bool any = false;
    for (uint r = 0; r < ROWS; ++r) {
      uint o = rows[r];
      bool absent = o == NONE || (ORDERED == 1u && (masks[r] & bit) == 0u);
      int src = absent ? -1 : (IDENTITY == 1u ? int(o) : table[o * K + k]);
      uint row = uint(src) - p.in_first;  // wraps for src < in_first
      valid[r] = src >= 0 && row < p.in_count;
      base[r] = valid[r] ? row * CIN : 0u;
      any = any || valid[r];
    }
    if (!any) continue;
    uint wrow = (k - p.w_first) * CIN * C4 + c4;  // W's first bound offset is w_first
    if (CIN % 4u == 0u) {
      // Four input channels per load: one gather of a vec4 per row instead of four (the sums still take
      // the channels in order).
      [[dont_unroll]] for (uint ci = 0; ci < CIN; ci += 4u) {
        vec4 xs[ROWS];
        for (uint r = 0; r < ROWS; ++r) xs[r] = valid[r] ? load_x4((base[r] + ci) / 4u) : vec4(0.0);
        [[dont_unroll]] for (uint q = 0; q < 4u; ++q) {
          vec4 wv[COL4];
          for (uint j = 0; j < COL4; ++j) wv[j] = load_w(wrow + (ci + q) * C4 + j);
          for (uint r = 0; r < ROWS; ++r)
            for (uint j = 0; j < COL4; ++j) acc[r * COL4 + j] += xs[r][q] * wv[j];
        }
      }
    } else {
      for (uint ci = 0; ci < CIN; ++ci) {
        vec4 wv[COL4];
        for (uint j = 0; j < COL4; ++j) wv[j] = load_w(wrow + ci * C4 + j);
        for (uint r = 0; r < ROWS; ++r) {
          float xv = valid[r] ? load_x(base[r] + ci) : 0.0;
          for (uint j = 0; j < COL4; ++j) acc[r * COL4 + j] += xv * wv[j];
        }
      }
    }
  }

  for (uint r = 0; r < ROWS; ++r) {
    uint o = rows[r];
    if (o == NONE) break;
    for (uint j = 0; j < COL4; ++j) store_y(o * C4 + c4 + j, finish(acc[r * COL4 + j], c4 + j));
  }
}
