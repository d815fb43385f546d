#version 450
#extension GL_GOOGLE_include_directive : require
// Mean of each site's rows (C channels per row), summed in sorted order (ascending item index within a
// site) and divided by the count: one invocation per (site, channel), no atomics, so runs are identical.
layout(local_size_x_id = 15) in;  // the host fits it to the device (Kernel: kAutoLocalSizeId)
#include "index.glsl"

layout(std430, binding = 0) readonly buffer Pairs { uvec2 pairs[]; };
layout(std430, binding = 1) readonly buffer Starts { uint site_start[]; };
layout(std430, binding = 2) readonly buffer Rows { float rows[]; };
layout(std430, binding = 3) writeonly buffer Means { float means[]; };
layout(std430, binding = 4) readonly buffer Count { uint site_count[]; };
layout(push_constant) uniform Push { uint channels; } p;

void main() {
  uint i = flat_index();
  uint sites = site_count[0];
  if (i >= sites * p.channels) return;
  uint site = i / p.channels, c = i % p.channels;
  uint first = site_start[site], last = site_start[site + 1u];
  float sum = 0.0;
  for (uint j = first; j < last; ++j) sum += rows[pairs[j].y * p.channels + c];
  means[i] = sum / float(last - first);
}
