#version 450
#extension GL_GOOGLE_include_directive : require
// Ground segmentation, step 1 (host_ref/ground_segmentation.h): each point's polar bin and the lowest z
// per bin. The bin comes from a rough guess (sqrt, atan) corrected by exactly rounded comparisons with the
// bin edges (r^2 against (k * size)^2) and the segment boundaries (cross products), so it is the CPU's bin
// bit for bit. The lowest z is an atomicMin over order-preserving integer keys: the same for any order.
layout(local_size_x_id = 15) in;
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Points { float xyz[]; };
layout(std430, binding = 1) readonly buffer Boundaries { vec2 boundary[]; };
layout(std430, binding = 2) writeonly buffer BinOfPoint { int bin_of_point[]; };
layout(std430, binding = 3) buffer Lowest { uint lowest[]; };
layout(push_constant) uniform Push { uint n, segments, bins; float bin_size; } p;

const float kPi = 3.14159265358979;

float cross_b(uint j, float x, float y) {
  precise float u = boundary[j].x * y;
  precise float v = boundary[j].y * x;
  precise float c = u - v;
  return c;
}

uint ordered_key(float z) {
  uint u = floatBitsToUint(z);
  return (u >> 31) != 0u ? ~u : (u | 0x80000000u);
}

int bin_of(float x, float y) {
  if (isnan(x) || isnan(y) || isinf(x) || isinf(y)) return -1;
  precise float xx = x * x;
  precise float yy = y * y;
  precise float r2 = xx + yy;
  precise float top = float(p.bins) * p.bin_size;
  precise float top2 = top * top;
  if (r2 == 0.0 || !(r2 < top2)) return -1;
  int k = clamp(int(sqrt(r2) / p.bin_size), 0, int(p.bins) - 1);
  for (int it = 0; it < 4 && k > 0; ++it) {
    precise float lo = float(k) * p.bin_size;
    precise float lo2 = lo * lo;
    if (lo2 <= r2) break;
    --k;
  }
  for (int it = 0; it < 4 && k + 1 < int(p.bins); ++it) {
    precise float hi = float(k + 1) * p.bin_size;
    precise float hi2 = hi * hi;
    if (r2 < hi2) break;
    ++k;
  }
  int M = int(p.segments);
  int j = int(floor((atan(y, x) + kPi) / (2.0 * kPi) * float(M)));
  j = ((j % M) + M) % M;
  for (int it = 0; it < 4 && cross_b(uint(j), x, y) < 0.0; ++it) j = (j + M - 1) % M;
  for (int it = 0; it < 4 && cross_b(uint((j + 1) % M), x, y) >= 0.0; ++it) j = (j + 1) % M;
  return j * int(p.bins) + k;
}

void main() {
  uint i = flat_index();
  if (i >= p.n) return;
  float z = xyz[3u * i + 2u];
  int b = (isnan(z) || isinf(z)) ? -1 : bin_of(xyz[3u * i], xyz[3u * i + 1u]);
  bin_of_point[i] = b;
  if (b >= 0) atomicMin(lowest[b], ordered_key(z));
}
