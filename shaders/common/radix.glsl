// Shared by radix_count.comp and radix_scatter.comp: one pass of an LSD radix sort of (key, value) pairs
// over 4-bit digits. A tile is WG invocations x ITEMS consecutive pairs per invocation; both kernels walk
// a tile the same way, so the scatter's ranks agree with the counts.
#ifndef FLOW4D_RADIX_GLSL
#define FLOW4D_RADIX_GLSL
const uint RADIX = 16u;
const uint ITEMS = 16u;

uint digit_of(uint key, uint shift) { return (key >> shift) & (RADIX - 1u); }
#endif
