#include "host_ref/point_head.h"

#include "flow4d/error.h"

namespace flow4d::ref {

void check_head(const RowMatrix& point_features, std::span<const int32_t> site, const RowMatrix& voxel_features,
                const HeadWeights& w) {
  if (size_t(point_features.rows()) != site.size()) throw Error("point_head: point features and sites differ in count");
  if (point_features.cols() + voxel_features.cols() != w.w1.rows() || w.b1.size() != size_t(w.w1.cols()) ||
      w.w2.rows() != w.w1.cols() || w.b2.size() != size_t(w.w2.cols()))
    throw Error("point_head: the weights do not fit the features");
  for (int32_t s : site)
    if (s >= voxel_features.rows()) throw Error("point_head: a point's site is past the voxel features");
}

HeadOutput point_head(const RowMatrix& point_features, std::span<const int32_t> site, const RowMatrix& voxel_features,
                      const HeadWeights& w) {
  check_head(point_features, site, voxel_features, w);
  const RowMatrix head_in = concat_rows(gather_rows(voxel_features, site), point_features);
  HeadOutput out;
  out.hidden = linear_rows(head_in, w.w1, {w.b1.data(), Activation::ReLU});
  out.residual = linear_rows(out.hidden, w.w2, {w.b2.data(), Activation::None});
  return out;
}

}  // namespace flow4d::ref
