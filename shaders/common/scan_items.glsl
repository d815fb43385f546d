// Values per invocation in the scan's two passes (scan_reduce, scan_blocks); ops::exclusive_scan sizes its
// blocks by it.
#ifndef FLOW4D_SCAN_ITEMS_GLSL
#define FLOW4D_SCAN_ITEMS_GLSL
const uint SCAN_ITEMS = 16u;
#endif
