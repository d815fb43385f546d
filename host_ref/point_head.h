#pragma once
// The CPU definition of the point head (docs/model.md §5): each pc0 point's voxel feature (the 4D
// network's output at its site, zeros for a dropped point) joined with its own 16 VFE features, then
// Linear + ReLU and Linear to the residual flow. The twin of shaders/point_head.comp.
#include <cstdint>
#include <span>
#include <vector>

#include "host_ref/sparse_conv.h"

namespace flow4d::ref {

struct HeadWeights {
  const RowMatrix& w1;  // 32 x 32: [voxel feature | point feature] -> hidden
  std::span<const float> b1;
  const RowMatrix& w2;  // 32 x 3: hidden -> residual
  std::span<const float> b2;
};

struct HeadOutput {
  RowMatrix hidden;    // n x 32, after the ReLU
  RowMatrix residual;  // n x 3
};

// `point_features` (n x 16) and `site` (n, -1 where dropped) are pc0's points; `voxel_features` is the
// network's output, one row per level-0 site.
HeadOutput point_head(const RowMatrix& point_features, std::span<const int32_t> site, const RowMatrix& voxel_features,
                      const HeadWeights& w);
// Throws unless the features, sites and weights fit together (the checks point_head makes).
void check_head(const RowMatrix& point_features, std::span<const int32_t> site, const RowMatrix& voxel_features,
                const HeadWeights& w);

}  // namespace flow4d::ref
