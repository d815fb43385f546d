// floor(RN(d / v)): the cell of offset d in voxels of size v as the CPU's IEEE division (and the authors'
// CUDA kernel) gives it, with 32-bit integer arithmetic for the exact part. GPU float division may be off
// by 2.5 ulp, and a point within an ulp of a voxel face would then land in the neighbouring voxel; so the
// float quotient only proposes a cell k, and two exact comparisons pick floor(RN(d / v)) from k - 1,
// k and k + 1 (below 2^21 even 3 ulp are under 0.8 of a cell).
// v must be a positive normal float. Returns -1 for NaN and negative d, and 0x7fffffff, beyond every grid
// (VoxelSpec keeps a side at most 65536 cells, the ground refinement's buffer limit about 23,000), for a
// quotient of 2^21 or more and for +infinity.
#ifndef FLOW4D_EXACT_CELL_GLSL
#define FLOW4D_EXACT_CELL_GLSL
const int CELL_BEYOND_GRID = 0x7fffffff;

// RN(d / v) >= j for an integer 1 <= j <= 2^21, d = dm 2^de and v = vm 2^ve (24-bit significands, the
// exponents' difference given). RN takes x up to j from x >= j - h, h half the gap below j: 2^(E-24), or
// 2^(E-25) where j = 2^E; a tie goes to j, whose significand is even. In integers:
// dm 2^(de-ve-E+25) >= (j 2^(25-E) - 2, or - 1) vm, both sides below 2^63, compared as (high, low) words.
bool rounds_to_at_least(uint j, uint dm, uint vm, int de_minus_ve) {
  int e = int(floatBitsToUint(float(j)) >> 23) - 127;  // floor(log2 j), exactly: j < 2^24
  uint a = (j << uint(25 - e)) - ((j & (j - 1u)) == 0u ? 1u : 2u);
  uint rh, rl;
  umulExtended(a, vm, rh, rl);
  // Clamping keeps the answer (below 0 the left side is under 2^24 and the right one at least 2^48; from
  // 39 up the left side is at least 2^62, the right one under 2^50) and spares lavapipe a branch.
  uint s = uint(clamp(de_minus_ve - e + 25, 0, 39));
  uint lh = s >= 32u ? dm << min(s - 32u, 31u) : (dm >> 1u) >> (31u - s);
  uint ll = s >= 32u ? 0u : dm << s;
  return lh > rh || (lh == rh && ll >= rl);
}

// No loops and no rarely taken branch with much work in it: lavapipe runs both sides of a branch for a
// SIMD vector whose lanes disagree (a long division kept for rare operands cost 2x the whole shader).
// `q` is the float quotient d / v, within 3 ulp.
int exact_cell(float d, float v, float q) {
  uint db = floatBitsToUint(d), vb = floatBitsToUint(v);
  int de = int((db >> 23) & 0xffu), ve = int((vb >> 23) & 0xffu);
  if (de == 255) return (db & 0x7fffffu) != 0u || (db >> 31) != 0u ? -1 : CELL_BEYOND_GRID;  // NaN, -inf / +inf
  if ((db >> 31) != 0u) return (db << 1) == 0u ? 0 : -1;  // -0, below the range
  if (de == 0) return 0;  // +0 or subnormal: under the (normal) voxel size, and rounding cannot reach 1
  if (!(q < 2097152.0)) return CELL_BEYOND_GRID;
  uint k = uint(floor(q));
  uint dm = (db & 0x7fffffu) | 0x800000u, vm = (vb & 0x7fffffu) | 0x800000u;
  uint cell = k == 0u ? 0u : k - 1u;
  if (k == 0u || rounds_to_at_least(k, dm, vm, de - ve)) cell = k;
  if (rounds_to_at_least(k + 1u, dm, vm, de - ve)) cell = k + 1u;
  return int(cell);
}

int exact_cell(float d, float v) { return exact_cell(d, v, d / v); }
#endif
