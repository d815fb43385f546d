#include "cpu/voxelize.h"

#include <algorithm>
#include <bit>

#include "flow4d/error.h"
#include "host_ref/occupancy_bitmap.h"

namespace flow4d::cpu {

Voxelization voxelize_fast(std::span<const FramePoints> frames, const VoxelSpec& spec) {
  const Grid grid = spec.grid();
  size_t total = 0;
  for (const FramePoints& f : frames) total += f.xyz.size() / 3;
  const uint64_t words = OccupancyBitmap::words_for(grid.volume());
  if (words > 8 * uint64_t(total) + (1u << 20)) return voxelize(frames, spec);  // a sparse, huge grid
  Voxelization v;
  v.sites.grid = grid;
  check_frames(frames, grid);
  v.warped.resize(3 * total);
  std::vector<uint32_t> key(total);
  size_t base = 0;
  for (const FramePoints& f : frames) {  // every point on its own: split over threads, same result
    const int64_t count = int64_t(f.xyz.size() / 3);
    // Nothing in this loop allocates or throws, so it needs no core::ParallelErrors.
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < count; ++i) {
      const auto w = warp_point(f.to_reference, f.xyz[3 * i], f.xyz[3 * i + 1], f.xyz[3 * i + 2]);
      std::copy(w.begin(), w.end(), v.warped.begin() + 3 * (base + size_t(i)));
      key[base + size_t(i)] = point_key(w.data(), spec, grid, f.t);
    }
    base += size_t(count);
  }
  const size_t n = total;

  OccupancyBitmap cells(grid.volume());
  for (uint32_t k : key)
    if (k != kNoKey) cells.mark(k);
  v.sites.keys = cells.ranked_keys();
  const size_t m = v.sites.size();
  v.point_site.assign(n, -1);
  v.site_start.assign(m + 1, 0);
  for (size_t p = 0; p < n; ++p) {
    const uint32_t k = key[p];
    if (k == kNoKey) continue;
    const int32_t s = cells.rank(k);
    v.point_site[p] = s;
    ++v.site_start[size_t(s) + 1];
  }
  for (size_t s = 0; s < m; ++s) v.site_start[s + 1] += v.site_start[s];
  v.order.resize(v.site_start[m]);
  std::vector<uint32_t> next(v.site_start.begin(), v.site_start.end() - 1);
  for (size_t p = 0; p < n; ++p)  // ascending p: each site's points stay in point order, as the sort leaves them
    if (v.point_site[p] >= 0) v.order[next[size_t(v.point_site[p])]++] = uint32_t(p);
  v.site_mean = site_means(v);
  return v;
}

}  // namespace flow4d::cpu
