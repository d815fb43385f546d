// The coarse-grid occupancy bitmap of a bitmap pooling (ops::downsample): bit k of word w is cell
// 32 w + k. Words are counted and scanned in groups of GROUP_WORDS, so the scan runs over an eighth as many
// values; the host pads the bitmap to whole groups.
#ifndef FLOW4D_POOL_BITMAP_GLSL
#define FLOW4D_POOL_BITMAP_GLSL
const uint GROUP_WORDS = 4;  // ops::downsample's kBitmapGroupWords
#endif
