#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// Mean of each site's rows (CHANNELS floats per row), summed in sorted order (ascending item index
// within a site) and divided by the count: one invocation per site, no atomics, so runs are identical.
// The channel count is a specialization constant: the sums stay in registers (an array indexed by a
// loop counter would live in memory on lavapipe), and each point's pair is read once, not once a channel.
// With ORDER_RUNS (ops::voxelize's bitmap path, whose runs come out of voxel_scatter.comp in the order its
// points ran) an invocation whose run turns out not to be in point order sorts it in place and sums again:
// up to SHORT_RUN pairs an insertion sort, past that a heapsort (m log m, so a voxel holding a whole frame
// does not cost m^2). Most runs are in order and are read once. The sums run in the sort path's order.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
layout(constant_id = 0) const uint CHANNELS = 3;
layout(constant_id = 1) const bool ORDER_RUNS = false;
#include "index.glsl"

layout(std430, binding = 0) buffer Pairs { uvec2 pairs[]; };  // written only with ORDER_RUNS
layout(std430, binding = 1) readonly buffer Starts { uint site_start[]; };
layout(std430, binding = 2) readonly buffer Rows { float rows[]; };
layout(std430, binding = 3) writeonly buffer Means { float means[]; };
layout(std430, binding = 4) readonly buffer Count { uint site_count[]; };

const uint SHORT_RUN = 32u;

void insertion_sort(uint first, uint last) {
  for (uint j = first + 1u; j < last; ++j) {
    uvec2 x = pairs[j];
    uint i = j;
    for (; i > first && pairs[i - 1u].y > x.y; --i) pairs[i] = pairs[i - 1u];
    pairs[i] = x;
  }
}

// Moves pairs[base + at] down the max-heap of n pairs at `base` until its children are smaller.
void sift_down(uint base, uint at, uint n) {
  uvec2 x = pairs[base + at];
  for (uint child = 2u * at + 1u; child < n; child = 2u * at + 1u) {
    if (child + 1u < n && pairs[base + child + 1u].y > pairs[base + child].y) ++child;
    if (pairs[base + child].y <= x.y) break;
    pairs[base + at] = pairs[base + child];
    at = child;
  }
  pairs[base + at] = x;
}

void heap_sort(uint first, uint last) {
  uint n = last - first;
  for (uint at = n / 2u; at > 0u; --at) sift_down(first, at - 1u, n);
  for (uint end = n - 1u; end > 0u; --end) {
    uvec2 top = pairs[first];
    pairs[first] = pairs[first + end];
    pairs[first + end] = top;
    sift_down(first, 0u, end);
  }
}

void sort_run(uint first, uint last) {
  if (last - first <= SHORT_RUN) insertion_sort(first, last);
  else heap_sort(first, last);
}

// The run's sums in the order its pairs lie; false if, with ORDER_RUNS, they lie out of point order.
bool sum_run(uint first, uint last, out float sum[CHANNELS]) {
  [[unroll]] for (uint c = 0u; c < CHANNELS; ++c) sum[c] = 0.0;
  uint previous = 0u;
  bool in_order = true;
  for (uint j = first; j < last; ++j) {
    uint point = pairs[j].y;
    if (ORDER_RUNS) in_order = in_order && point >= previous;
    previous = point;
    [[unroll]] for (uint c = 0u; c < CHANNELS; ++c) sum[c] += rows[point * CHANNELS + c];
  }
  return in_order;
}

void main() {
  uint site = flat_index();
  if (site >= site_count[0]) return;
  uint first = site_start[site], last = site_start[site + 1u];
  float sum[CHANNELS];
  if (!sum_run(first, last, sum)) {  // most runs are in order already: read once, never written
    sort_run(first, last);
    sum_run(first, last, sum);
  }
  float n = float(last - first);
  [[unroll]] for (uint c = 0u; c < CHANNELS; ++c) means[site * CHANNELS + c] = sum[c] / n;
}
