// floor(RN(d / v)) exactly, with 32-bit integer arithmetic only. GPU float division may be off by 2.5 ulp,
// and a point within an ulp of a voxel face would then land in the neighbouring voxel; this computes the
// correctly rounded float32 quotient as the authors' CUDA kernel (and IEEE division on the CPU) does:
// a 26-bit long division of the significands, round to nearest even on 24 bits, then floor.
// v must be a positive normal float. Returns -1 for NaN and negative d, 0x7fffffff for huge or infinite.
#ifndef FLOW4D_EXACT_CELL_GLSL
#define FLOW4D_EXACT_CELL_GLSL
int exact_cell(float d, float v) {
  uint db = floatBitsToUint(d), vb = floatBitsToUint(v);
  int de = int((db >> 23) & 0xffu), ve = int((vb >> 23) & 0xffu);
  uint dm = db & 0x7fffffu, vm = (vb & 0x7fffffu) | 0x800000u;
  if (de == 255) return (dm != 0u || (db >> 31) != 0u) ? -1 : 0x7fffffff;  // NaN, -inf / +inf
  if ((db & 0x7fffffffu) == 0u) return 0;                                  // +0 and -0
  if ((db >> 31) != 0u) return -1;                                        // below the range
  if (de == 0) {  // subnormal: normalise the significand
    while ((dm & 0x800000u) == 0u) { dm <<= 1; de -= 1; }
    de += 1;
  } else {
    dm |= 0x800000u;
  }
  int e = de - ve;  // d / v = (dm / vm) * 2^e
  if (dm < vm) { dm <<= 1; e -= 1; }
  uint q = 0u, r = dm;  // dm / vm in [1, 2): 26 quotient bits, MSB first
  for (int i = 0; i < 26; ++i) {
    q <<= 1;
    if (r >= vm) { r -= vm; q |= 1u; }
    r <<= 1;
  }
  uint m = q >> 2, guard = q & 3u;  // 24-bit significand and the two bits below it; r != 0 is sticky
  if (guard > 2u || (guard == 2u && (r != 0u || (m & 1u) != 0u))) {
    m += 1u;
    if (m == 0x1000000u) { m = 0x800000u; e += 1; }
  }
  int shift = e - 23;  // the rounded quotient is m * 2^shift
  if (shift >= 0) return e >= 31 ? 0x7fffffff : int(m << uint(shift));
  if (shift <= -24) return 0;
  return int(m >> uint(-shift));
}
#endif
