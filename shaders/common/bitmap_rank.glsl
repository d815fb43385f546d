// The row of a set cell of an occupancy bitmap (ops/occupancy_bitmap.h): its group's first row plus the
// set bits before it in the group. Include after pool_bitmap.glsl and the declarations of bitmap[] and
// first_row[].
#ifndef FLOW4D_BITMAP_RANK_GLSL
#define FLOW4D_BITMAP_RANK_GLSL
uint bitmap_rank(uint key) {
  uint word = key >> 5, row = first_row[word / GROUP_WORDS];
  for (uint w = word - word % GROUP_WORDS; w < word; ++w) row += uint(bitCount(bitmap[w]));
  return row + uint(bitCount(bitmap[word] & ((1u << (key & 31u)) - 1u)));
}
#endif
