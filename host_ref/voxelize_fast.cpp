#include "host_ref/voxelize_fast.h"

#include <bit>

#include "flow4d/error.h"

namespace flow4d::ref {

Voxelization voxelize_fast(std::span<const FramePoints> frames, const VoxelSpec& spec) {
  const Grid grid = spec.grid();
  size_t total = 0;
  for (const FramePoints& f : frames) total += f.xyz.size() / 3;
  const uint64_t words = (grid.volume() + 63) / 64;
  if (words > 8 * uint64_t(total) + (1u << 20)) return voxelize(frames, spec);  // a sparse, huge grid
  Voxelization v;
  v.sites.grid = grid;
  v.warped.reserve(3 * total);
  const std::vector<uint32_t> key = point_keys(frames, spec, v.warped);
  const size_t n = key.size();

  std::vector<uint64_t> bits(words, 0);
  for (uint32_t k : key)
    if (k != kNoKey) bits[k / 64] |= uint64_t(1) << (k % 64);
  std::vector<uint32_t> first_site(words);  // sites before word w: the set bits below it
  for (uint64_t w = 0; w < words; ++w) {
    first_site[w] = uint32_t(v.sites.keys.size());
    for (uint64_t b = bits[w]; b; b &= b - 1) v.sites.keys.push_back(uint32_t(w * 64 + uint64_t(std::countr_zero(b))));
  }
  const size_t m = v.sites.size();
  v.point_site.assign(n, -1);
  v.site_start.assign(m + 1, 0);
  for (size_t p = 0; p < n; ++p) {
    const uint32_t k = key[p];
    if (k == kNoKey) continue;
    const uint64_t below = bits[k / 64] & ((uint64_t(1) << (k % 64)) - 1);
    const int32_t s = int32_t(first_site[k / 64] + uint32_t(std::popcount(below)));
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

}  // namespace flow4d::ref
