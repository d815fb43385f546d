#include "host_ref/voxelize.h"

#include <algorithm>
#include <cmath>

#include "flow4d/error.h"

namespace flow4d::ref {

std::array<float, 3> warp_point(const Transform& T, float x, float y, float z) {
  std::array<float, 3> out;
  for (int r = 0; r < 3; ++r) {
    // Built with -ffp-contract=off: each line is one rounded operation.
    float a = T.m[r][0] * x;
    float b = T.m[r][1] * y;
    float s = a + b;
    float c = T.m[r][2] * z;
    s = s + c;
    out[r] = s + T.m[r][3];
  }
  return out;
}

std::vector<float> warp_points(std::span<const float> xyz, const Transform& T) {
  std::vector<float> out(xyz.size());
  for (size_t i = 0; i + 2 < xyz.size(); i += 3) {
    const auto p = warp_point(T, xyz[i], xyz[i + 1], xyz[i + 2]);
    std::copy(p.begin(), p.end(), out.begin() + i);
  }
  return out;
}

int64_t voxel_cell(float p, float min, float voxel) {
  const float d = p - min;
  const float q = d / voxel;    // IEEE float32 division: correctly rounded
  if (!(q >= 0.0f)) return -1;  // NaN or below the range
  if (q >= 4294967296.0f) return INT64_MAX;
  return int64_t(std::floor(q));
}

uint32_t point_key(const float w[3], const VoxelSpec& spec, const Grid& grid, uint32_t t) {
  const int64_t cx = voxel_cell(w[0], spec.min[0], spec.voxel);
  const int64_t cy = voxel_cell(w[1], spec.min[1], spec.voxel);
  const int64_t cz = voxel_cell(w[2], spec.min[2], spec.voxel);
  const bool inside = cx >= 0 && cy >= 0 && cz >= 0 && cx < grid.x && cy < grid.y && cz < grid.z;
  return inside ? key_of({int32_t(cx), int32_t(cy), int32_t(cz), int32_t(t)}, grid) : kNoKey;
}

void check_frames(std::span<const FramePoints> frames, const Grid& grid) {
  for (const FramePoints& f : frames) {
    if (f.xyz.size() % 3) throw Error("a frame's points are not a multiple of 3 floats");
    if (f.t >= grid.t) throw Error("frame time index " + std::to_string(f.t) + " is outside the grid's T");
  }
}

std::vector<uint32_t> point_keys(std::span<const FramePoints> frames, const VoxelSpec& spec,
                                 std::vector<float>& warped) {
  const Grid grid = spec.grid();
  check_frames(frames, grid);
  std::vector<uint32_t> key;
  for (const FramePoints& f : frames) {
    const auto w = warp_points(f.xyz, f.to_reference);
    warped.insert(warped.end(), w.begin(), w.end());
    for (size_t i = 0; i < w.size() / 3; ++i) key.push_back(point_key(&w[3 * i], spec, grid, f.t));
  }
  return key;
}

std::vector<float> site_means(const Voxelization& v) {
  std::vector<float> mean(3 * v.sites.size());
  for (size_t s = 0; s < v.sites.size(); ++s) {
    float sum[3] = {0, 0, 0};
    for (uint32_t j = v.site_start[s]; j < v.site_start[s + 1]; ++j)
      for (int a = 0; a < 3; ++a) sum[a] += v.warped[3 * v.order[j] + a];
    const float count = float(v.site_points(s));
    for (int a = 0; a < 3; ++a) mean[3 * s + a] = sum[a] / count;
  }
  return mean;
}

Voxelization voxelize(std::span<const FramePoints> frames, const VoxelSpec& spec) {
  Voxelization v;
  v.sites.grid = spec.grid();
  const std::vector<uint32_t> key = point_keys(frames, spec, v.warped);
  std::vector<std::pair<uint32_t, uint32_t>> keyed;  // (key, point index) of valid points
  for (size_t p = 0; p < key.size(); ++p)
    if (key[p] != kNoKey) keyed.push_back({key[p], uint32_t(p)});
  std::sort(keyed.begin(), keyed.end());
  v.point_site.assign(key.size(), -1);
  for (size_t i = 0; i < keyed.size(); ++i) {
    if (i == 0 || keyed[i].first != keyed[i - 1].first) {
      v.sites.keys.push_back(keyed[i].first);
      v.site_start.push_back(uint32_t(i));
    }
    v.order.push_back(keyed[i].second);
    v.point_site[keyed[i].second] = int32_t(v.sites.keys.size() - 1);
  }
  v.site_start.push_back(uint32_t(keyed.size()));
  v.site_mean = site_means(v);
  return v;
}

RowMatrix segment_mean(const RowMatrix& rows, const Voxelization& v) {
  if (size_t(rows.rows()) != v.point_site.size()) throw Error("segment_mean: one row per point expected");
  RowMatrix out = RowMatrix::Zero(v.sites.size(), rows.cols());
  for (size_t s = 0; s < v.sites.size(); ++s) {
    for (uint32_t j = v.site_start[s]; j < v.site_start[s + 1]; ++j) out.row(s) += rows.row(v.order[j]);
    out.row(s) /= float(v.site_points(s));
  }
  return out;
}

}  // namespace flow4d::ref
