#include "host_ref/point_features.h"

#include <algorithm>

namespace flow4d::ref {

void vfe_point_features(const Voxelization& v, const VoxelSpec& spec, size_t i, int32_t s, float f[9]) {
  std::fill(f, f + 9, 0.0f);
  if (s < 0) return;
  const Coord c = v.sites.coord(size_t(s));
  const int32_t cell[3] = {c.x, c.y, c.z};
  const float half = spec.voxel / 2;
  for (int a = 0; a < 3; ++a) {
    const float p = v.warped[3 * i + a];
    const float centre = (float(cell[a]) * spec.voxel + half) + spec.min[a];
    f[a] = p;
    f[3 + a] = p - v.site_mean[3 * size_t(s) + a];
    f[6 + a] = p - centre;
  }
}

RowMatrix vfe_features(const Voxelization& v, const VoxelSpec& spec) {
  const size_t n = v.point_site.size();
  RowMatrix f(n, 9);
  for (size_t i = 0; i < n; ++i) vfe_point_features(v, spec, i, v.point_site[i], f.row(Eigen::Index(i)).data());
  return f;
}

}  // namespace flow4d::ref

namespace flow4d::ref {

RowMatrix voxel_features(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias) {
  return segment_mean(linear_rows(vfe_features(v, spec), w, {bias, Activation::ReLU}), v);
}

}  // namespace flow4d::ref
