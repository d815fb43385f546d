#pragma once
// The CPU executor's point head: ref::point_head's result within float rounding, with its first layer as a
// two-term conv (cpu/conv.h, on the executor's kernels): the voxel
// features gathered through a one-offset map from each point to its site, and the point features as an
// identity term. No joined n x 32 input is formed, and the 32 x 32 layer runs at the convs' rate instead
// of Eigen's as built.
#include "cpu/row_gemm.h"
#include "host_ref/point_head.h"

namespace flow4d::cpu {

// The executor computes the definitions' results, in their vocabulary.
using namespace ref;

HeadOutput point_head_fast(const RowMatrix& point_features, std::span<const int32_t> site,
                           const RowMatrix& voxel_features, const HeadWeights& w, CpuKernels kernels);

}  // namespace flow4d::cpu
