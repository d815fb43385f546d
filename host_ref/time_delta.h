#pragma once
// DeltaFlow's delta (OpenSceneFlow, src/models/deltaflow.py): the frames' voxel features, on one 4D site
// set (x, y, z, t; t = 0 the oldest frame, T - 1 = pc1, as the voxelizer numbers frames), folded into one
// 3D tensor over the union of the frames' (x, y, z) sites:
//
//   D(v) = sum over k = 0 .. T-2 of  c_k * (f_{T-1}(v) - f_{T-2-k}(v)),   c_k = fl32(fl32(decay^k) / (T - 1))
//
// k is DeltaFlow's time index (0 = pc0, 1 = the frame before it, ...), so pc1's features are compared with
// each earlier frame's, recent frames weighted more; a frame without a site at v contributes a zero row,
// and a site of pc1 alone keeps sum(c_k) f_{T-1}. The division by T - 1 (the frames other than pc1) is
// folded into the coefficients. Terms are added in k order, every operation rounded to float32, none fused.
// The executors compute D as a pooling over t with weights sum(c_k) I for pc1 and -c_k I for frame
// T - 2 - k (src/model/graph_deltaflow.cpp), a few float32 roundings from this; so do the authors, who add
// the products f1 * w_k and -f_k * w_k as separate sparse entries and divide at the end.
#include <cstdint>
#include <vector>

#include "core/sparse.h"

namespace flow4d::ref {

using namespace core;

// c_0 .. c_{T-2} for T = `frames` (2 .. 16); throws for other frame counts or a decay that is not finite.
std::vector<float> delta_coefficients(uint32_t frames, double decay);

struct TimeDelta {
  SiteSet sites;       // the union, on the grid with t = 1, canonical order
  RowMatrix features;  // one row per site
};

// `features` has one row per site of `sites` (whose grid's t is the frame count).
TimeDelta time_delta(const SiteSet& sites, const RowMatrix& features, const std::vector<float>& coefficients);

}  // namespace flow4d::ref
