#include "host_ref/point_features.h"

namespace flow4d::ref {

RowMatrix vfe_features(const Voxelization& v, const VoxelSpec& spec) {
  const size_t n = v.point_site.size();
  RowMatrix f = RowMatrix::Zero(n, 9);
  const float half = spec.voxel / 2;
  for (size_t i = 0; i < n; ++i) {
    const int32_t s = v.point_site[i];
    if (s < 0) continue;
    const Coord c = v.sites.coord(size_t(s));
    const int32_t cell[3] = {c.x, c.y, c.z};
    for (int a = 0; a < 3; ++a) {
      const float p = v.warped[3 * i + a];
      const float centre = (float(cell[a]) * spec.voxel + half) + spec.min[a];
      f(i, a) = p;
      f(i, 3 + a) = p - v.site_mean[3 * size_t(s) + a];
      f(i, 6 + a) = p - centre;
    }
  }
  return f;
}

}  // namespace flow4d::ref

namespace flow4d::ref {

RowMatrix voxel_features(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias) {
  return segment_mean(linear_rows(vfe_features(v, spec), w, {bias, Activation::ReLU}), v);
}

}  // namespace flow4d::ref
