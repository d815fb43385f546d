#include "host_ref/kernel_map.h"

#include <algorithm>
#include <unordered_map>

#include "flow4d/error.h"

namespace flow4d::ref {

void check_submanifold_kernel(const KernelShape& kernel) {
  for (int a = 0; a < 4; ++a)
    if (kernel.k[a] != 1 && kernel.k[a] != 3)
      throw Error("submanifold kernel " + kernel.str() + ": every dimension must be 1 or 3");
}

KernelMap submanifold_map(const SiteSet& sites, const KernelShape& kernel) {
  check_submanifold_kernel(kernel);
  std::unordered_map<uint32_t, int32_t> row_of;
  for (size_t i = 0; i < sites.size(); ++i) row_of[sites.keys[i]] = int32_t(i);
  KernelMap m{uint32_t(sites.size()), uint32_t(kernel.volume()), {}};
  m.table.assign(size_t(m.n_out) * m.K, -1);
  for (uint32_t o = 0; o < m.n_out; ++o) {
    const Coord c = sites.coord(o);
    for (uint32_t k = 0; k < m.K; ++k) {
      const Coord r = offset_of(int32_t(k), kernel);
      const Coord n{c.x + r.x - kernel.k[0] / 2, c.y + r.y - kernel.k[1] / 2, c.z + r.z - kernel.k[2] / 2,
                    c.t + r.t - kernel.k[3] / 2};
      if (!sites.grid.contains(n)) continue;
      auto it = row_of.find(key_of(n, sites.grid));
      if (it != row_of.end()) m.table[size_t(o) * m.K + k] = it->second;
    }
  }
  return m;
}

Grid downsampled_grid(const Grid& in, const KernelShape& stride) {
  const uint32_t dims[4] = {in.x, in.y, in.z, in.t};
  uint32_t out[4];
  for (int a = 0; a < 4; ++a) {
    if (stride.k[a] < 1) throw Error("downsample stride " + stride.str() + " must be positive");
    if (dims[a] < uint32_t(stride.k[a])) throw Error("downsample stride " + stride.str() + " is larger than the grid");
    out[a] = (dims[a] - stride.k[a]) / stride.k[a] + 1;
  }
  return {out[0], out[1], out[2], out[3]};
}

Downsample downsample(const SiteSet& sites, const KernelShape& stride) {
  Downsample d;
  d.stride = stride;
  d.out.grid = downsampled_grid(sites.grid, stride);
  const auto& s = stride.k;
  std::vector<uint32_t> child_key(sites.size(), kNoKey);
  d.offset.assign(sites.size(), 0);
  for (size_t i = 0; i < sites.size(); ++i) {
    const Coord c = sites.coord(i);
    const Coord o{c.x / s[0], c.y / s[1], c.z / s[2], c.t / s[3]};
    const Coord r{c.x % s[0], c.y % s[1], c.z % s[2], c.t % s[3]};
    d.offset[i] = ((r.x * s[1] + r.y) * s[2] + r.z) * s[3] + r.t;
    if (d.out.grid.contains(o)) child_key[i] = key_of(o, d.out.grid);
  }
  d.out.keys = child_key;
  std::sort(d.out.keys.begin(), d.out.keys.end());
  d.out.keys.erase(std::unique(d.out.keys.begin(), d.out.keys.end()), d.out.keys.end());
  if (!d.out.keys.empty() && d.out.keys.back() == kNoKey) d.out.keys.pop_back();

  d.map = {uint32_t(d.out.size()), uint32_t(stride.volume()), {}};
  d.map.table.assign(size_t(d.map.n_out) * d.map.K, -1);
  d.parent.assign(sites.size(), -1);
  for (size_t i = 0; i < sites.size(); ++i) {
    if (child_key[i] == kNoKey) continue;
    const auto o = std::lower_bound(d.out.keys.begin(), d.out.keys.end(), child_key[i]) - d.out.keys.begin();
    d.parent[i] = int32_t(o);
    d.map.table[size_t(o) * d.map.K + d.offset[i]] = int32_t(i);
  }
  return d;
}

KernelMap inverse_map(const Downsample& down) {
  KernelMap m{uint32_t(down.parent.size()), down.map.K, {}};
  m.table.assign(size_t(m.n_out) * m.K, -1);
  for (uint32_t i = 0; i < m.n_out; ++i)
    if (down.parent[i] >= 0) m.table[size_t(i) * m.K + down.offset[i]] = down.parent[i];
  return m;
}

}  // namespace flow4d::ref
