#pragma once
// Warping and dynamic voxelization (docs/model.md §1-2): the CPU definition the GPU path must match bit
// for bit on every integer output and on the warped points.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "host_ref/sparse.h"

namespace flow4d::ref {

// A rigid transform as the top 3 rows of a 4x4 matrix, float32 (already rounded from the float64
// pose product, §1).
struct Transform {
  std::array<std::array<float, 4>, 3> m = {{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}}};
  static Transform identity() { return {}; }
};

// x' = ((r00*x + r01*y) + r02*z) + t0 (and y', z'), each operation rounded to float32, none fused.
std::array<float, 3> warp_point(const Transform& T, float x, float y, float z);
std::vector<float> warp_points(std::span<const float> xyz, const Transform& T);

// The voxel grid of one model: point cloud range, cubic voxel size, frames along t.
struct VoxelSpec {
  std::array<float, 3> min = {-51.2f, -51.2f, -3.2f};
  std::array<float, 3> max = {51.2f, 51.2f, 3.2f};
  float voxel = 0.2f;
  uint32_t frames = 1;
  // X, Y, Z = round((max - min) / voxel), T = frames. Throws on a degenerate spec.
  Grid grid() const;
  bool operator==(const VoxelSpec&) const = default;
};

// floor(fl32(fl32(p - min) / voxel)): the cell index along one axis, computed as the authors' CUDA
// kernel does with a correctly rounded float32 quotient. Returns -1 for NaN or below-range points.
int64_t voxel_cell(float p, float min, float voxel);

struct FramePoints {
  std::span<const float> xyz;  // 3 floats per point
  Transform to_reference;      // warp into the reference (pc1) ego frame
  uint32_t t = 0;              // time index of this frame
};

// Points of all frames, concatenated in frame order, grouped into sites.
struct Voxelization {
  SiteSet sites;                     // canonical order
  std::vector<float> warped;         // 3 per point (all frames)
  std::vector<int32_t> point_site;   // per point: its site, or -1 when dropped (NaN, out of range)
  std::vector<uint32_t> order;       // valid points grouped by site, ascending point index within a site
  std::vector<uint32_t> site_start;  // size M + 1: site s owns order[site_start[s] .. site_start[s+1])
  std::vector<float> site_mean;      // 3 per site: float32 mean of its points, summed in `order`
  uint32_t site_points(size_t s) const { return site_start[s + 1] - site_start[s]; }
};

Voxelization voxelize(std::span<const FramePoints> frames, const VoxelSpec& spec);

// Its parts. Every frame's points warped (appended to `warped`) and each point's cell key, kNoKey where
// the point is dropped (NaN, out of range); the key of one warped point; the frames' own checks (whole
// points, a time index inside the grid), which throw.
std::vector<uint32_t> point_keys(std::span<const FramePoints> frames, const VoxelSpec& spec, std::vector<float>& warped);
uint32_t point_key(const float warped[3], const VoxelSpec& spec, const Grid& grid, uint32_t t);
void check_frames(std::span<const FramePoints> frames, const Grid& grid);
// The float32 mean of each site's warped points, summed in `order` and divided by the count.
std::vector<float> site_means(const Voxelization& v);

// Mean of each site's rows of `rows` (one row per point), summed in `order` and divided by the count.
RowMatrix segment_mean(const RowMatrix& rows, const Voxelization& v);

}  // namespace flow4d::ref
