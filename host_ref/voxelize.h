#pragma once
// Warping and dynamic voxelization (docs/model.md §1-2): the CPU definition the GPU path must match bit
// for bit on every integer output and on the warped points.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/sparse.h"
#include "core/voxel_spec.h"

namespace flow4d::ref {

using namespace core;

// x' = ((r00*x + r01*y) + r02*z) + t0 (and y', z'), each operation rounded to float32, none fused.
std::array<float, 3> warp_point(const Transform& T, float x, float y, float z);
std::vector<float> warp_points(std::span<const float> xyz, const Transform& T);

// floor(fl32(fl32(p - min) / voxel)): the cell index along one axis, computed as the authors' CUDA
// kernel does with a correctly rounded float32 quotient. Returns -1 for NaN or below-range points.
int64_t voxel_cell(float p, float min, float voxel);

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
std::vector<uint32_t> point_keys(std::span<const FramePoints> frames, const VoxelSpec& spec,
                                 std::vector<float>& warped);
uint32_t point_key(const float warped[3], const VoxelSpec& spec, const Grid& grid, uint32_t t);
void check_frames(std::span<const FramePoints> frames, const Grid& grid);
// The float32 mean of each site's warped points, summed in `order` and divided by the count.
std::vector<float> site_means(const Voxelization& v);

// Mean of each site's rows of `rows` (one row per point), summed in `order` and divided by the count.
RowMatrix segment_mean(const RowMatrix& rows, const Voxelization& v);

}  // namespace flow4d::ref
