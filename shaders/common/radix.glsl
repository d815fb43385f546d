// Shared by radix_count.comp and radix_scatter.comp: one pass of an LSD radix sort of (key, value) pairs
// over 4-bit digits. A tile is WG invocations x ITEMS consecutive pairs per invocation; both kernels walk
// a tile the same way, so the scatter's ranks agree with the counts.
#ifndef FLOW4D_RADIX_GLSL
#define FLOW4D_RADIX_GLSL
const uint RADIX = 16u;
const uint ITEMS = 16u;

uint digit_of(uint key, uint shift) { return (key >> shift) & (RADIX - 1u); }

// An invocation's count per digit, packed 8 bits a digit (ITEMS < 256) into one uvec4: digit d in byte
// d % 4 of component d / 4. Adding and reading a count by a digit that differs per lane then needs no
// array indexed by it, which lavapipe keeps in memory and reaches lane by lane.
uvec4 count_one(uint d) { return uvec4(equal(uvec4(d >> 2u), uvec4(0u, 1u, 2u, 3u))) << ((d & 3u) * 8u); }
uint count_of(uvec4 packed, uint d) {
  uint q = d >> 2u;
  uint word = q == 0u ? packed.x : q == 1u ? packed.y : q == 2u ? packed.z : packed.w;
  return (word >> ((d & 3u) * 8u)) & 0xFFu;
}
#endif
