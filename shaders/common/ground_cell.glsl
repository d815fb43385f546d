// The refinement cell of a point (host_ref/ground_segmentation.h, refine_cell_of): floor((x + R) / c) on
// each axis with the correctly rounded quotient (exact_cell), so it is the CPU's cell bit for bit.
#ifndef FLOW4D_GROUND_CELL_GLSL
#define FLOW4D_GROUND_CELL_GLSL
#include "exact_cell.glsl"
int ground_cell(float x, float y, float range, float cell, int cells) {
  precise float dx = x + range;
  precise float dy = y + range;
  int cx = exact_cell(dx, cell), cy = exact_cell(dy, cell);
  if (cx < 0 || cy < 0 || cx >= cells || cy >= cells) return -1;
  return cx * cells + cy;
}
#endif
