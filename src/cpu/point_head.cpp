#include "cpu/point_head.h"

#include "cpu/conv.h"

namespace flow4d::cpu {

HeadOutput point_head_fast(const RowMatrix& point_features, std::span<const int32_t> site,
                           const RowMatrix& voxel_features, const HeadWeights& w, CpuKernels kernels) {
  check_head(point_features, site, voxel_features, w);
  const uint32_t cv = uint32_t(voxel_features.cols()), cp = uint32_t(point_features.cols()),
                 hidden = uint32_t(w.w1.cols());
  const KernelMap to_site{uint32_t(site.size()), 1, std::vector<int32_t>(site.begin(), site.end())};
  ConvWeights voxel_part(1, cv, hidden), point_part(1, cp, hidden);
  voxel_part.w = w.w1.topRows(cv);
  point_part.w = w.w1.bottomRows(cp);
  // check_head has held every site below the voxel features' rows: the conv need not scan them again.
  const std::vector<ConvTerm> terms = {{&voxel_features, &to_site, &voxel_part, true},
                                       {&point_features, nullptr, &point_part}};
  HeadOutput out;
  out.hidden = sparse_conv(terms, {w.b1.data(), Activation::ReLU}, kernels);
  out.residual = linear_rows(out.hidden, w.w2, {w.b2.data(), Activation::None});
  return out;
}

}  // namespace flow4d::cpu
