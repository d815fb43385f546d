// Which row group a workgroup takes when a conv's rows are spread (SPREAD_GROUPS 1): the workgroups along
// the rows' axis read a table of SPREAD_COLUMNS columns, filled with the row groups row by row, column by
// column, so any contiguous run of workgroup indices holds row groups from the whole range. Why: lavapipe
// hands each of its threads one contiguous share of a dispatch's workgroups (a thread takes
// groups / threads of them at once), and in mask order (ops/conv_order.h) what a row group costs changes
// along the range, so with one channel block the first thread got the cheap rows and waited on the
// second. A bijection on 0 .. n - 1 for every n, so every row group is computed once. CPU twin:
// ref::spread_group (host_ref/conv_tiles.h).
#ifndef FLOW4D_SPREAD_GROUPS_GLSL
#define FLOW4D_SPREAD_GROUPS_GLSL
const uint SPREAD_COLUMNS = 16u;
uint spread_group(uint g, uint n) {
  uint rows = (n + SPREAD_COLUMNS - 1u) / SPREAD_COLUMNS;  // table rows, the last one partial
  uint full = n - (rows - 1u) * SPREAD_COLUMNS;            // columns that reach the last row: 1 .. 16
  uint c, r;
  if (g < full * rows) {
    c = g / rows;
    r = g % rows;
  } else {  // rows >= 2 here; max() keeps a lane that runs this side for nothing from dividing by zero
    uint h = g - full * rows, short_rows = max(rows - 1u, 1u);
    c = full + h / short_rows;
    r = h % short_rows;
  }
  return r * SPREAD_COLUMNS + c;
}
#endif
