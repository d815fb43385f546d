#include "cpu/kernel_map.h"

#include <algorithm>
#include <bit>

#include "core/parallel.h"
#include "host_ref/occupancy_bitmap.h"

namespace flow4d::cpu {

namespace {

// A neighbour's key minus the site's, where both lie in the grid: keys are linear in the coordinates.
int64_t key_delta(const Coord& r, const Grid& g) {
  return ((int64_t(r.x) * g.y + r.y) * int64_t(g.z) + r.z) * int64_t(g.t) + r.t;
}

}  // namespace

KernelMap submanifold_map_fast(const SiteSet& sites, const KernelShape& kernel) {
  check_submanifold_kernel(kernel);
  const Grid& g = sites.grid;
  KernelMap m{uint32_t(sites.size()), uint32_t(kernel.volume()), {}};
  m.table.resize(size_t(m.n_out) * m.K);
  std::vector<Coord> step(m.K);
  std::vector<int64_t> delta(m.K);
  for (uint32_t k = 0; k < m.K; ++k) {
    const Coord r = offset_of(int32_t(k), kernel);
    step[k] = {r.x - kernel.k[0] / 2, r.y - kernel.k[1] / 2, r.z - kernel.k[2] / 2, r.t - kernel.k[3] / 2};
    delta[k] = key_delta(step[k], g);
  }
  const int64_t n = int64_t(m.n_out), K = m.K;
  const uint32_t* keys = sites.keys.data();
  int32_t* table = m.table.data();
  constexpr int64_t kBlock = 2048;
  core::ParallelErrors errors;  // each block's cursors are allocated: a bad_alloc must reach the caller
#pragma omp parallel for schedule(static)
  for (int64_t b = 0; b < (n + kBlock - 1) / kBlock; ++b)
    errors.run([&] {
      const int64_t first = b * kBlock, last = std::min(n, first + kBlock);
      // Per offset, the first site whose key is not below the block's first target; as the sites' keys
      // ascend so do the targets, so each cursor only moves forward.
      std::vector<int64_t> at(m.K);
      for (int64_t k = 0; k < K; ++k)
        at[size_t(k)] = std::lower_bound(keys, keys + n, std::max<int64_t>(0, keys[first] + delta[size_t(k)])) - keys;
      for (int64_t o = first; o < last; ++o) {
        const Coord c = sites.coord(size_t(o));
        for (int64_t k = 0; k < K; ++k) {
          int32_t& entry = table[o * K + k];
          entry = -1;
          const Coord& r = step[size_t(k)];
          if (!g.contains({c.x + r.x, c.y + r.y, c.z + r.z, c.t + r.t})) continue;
          const int64_t target = int64_t(keys[o]) + delta[size_t(k)];
          int64_t& p = at[size_t(k)];
          while (p < n && keys[p] < target) ++p;
          if (p < n && keys[p] == target) entry = int32_t(p);
        }
      }
    });
  errors.rethrow();
  return m;
}

namespace {

// A site's parent key (kNoKey beyond the output grid) and offset index, as ref::downsample computes them.
uint32_t parent_of(const SiteSet& sites, size_t i, const Grid& out_grid, const KernelShape& stride, int32_t* offset) {
  const auto& s = stride.k;
  const Coord c = sites.coord(i);
  const Coord o{c.x / s[0], c.y / s[1], c.z / s[2], c.t / s[3]};
  *offset = (((c.x % s[0]) * s[1] + c.y % s[1]) * s[2] + c.z % s[2]) * s[3] + c.t % s[3];
  return out_grid.contains(o) ? key_of(o, out_grid) : kNoKey;
}

}  // namespace

Downsample downsample_fast(const SiteSet& sites, const KernelShape& stride) {
  const Grid out_grid = downsampled_grid(sites.grid, stride);
  const uint64_t words = OccupancyBitmap::words_for(out_grid.volume());
  if (words > 4 * uint64_t(sites.size()) + (1u << 19)) return downsample(sites, stride);  // the device's rule, in bytes
  Downsample d;
  d.stride = stride;
  d.out.grid = out_grid;
  const size_t n = sites.size();
  OccupancyBitmap parents(out_grid.volume());
  std::vector<uint32_t> parent_key(n);
  d.offset.resize(n);
  for (size_t i = 0; i < n; ++i) {
    parent_key[i] = parent_of(sites, i, out_grid, stride, &d.offset[i]);
    if (parent_key[i] != kNoKey) parents.mark(parent_key[i]);
  }
  d.out.keys = parents.ranked_keys();
  d.map = {uint32_t(d.out.size()), uint32_t(stride.volume()), {}};
  d.map.table.assign(size_t(d.map.n_out) * d.map.K, -1);
  d.parent.assign(n, -1);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t key = parent_key[i];
    if (key == kNoKey) continue;
    const int32_t row = parents.rank(key);
    d.parent[i] = row;
    d.map.table[size_t(row) * d.map.K + d.offset[i]] = int32_t(i);
  }
  return d;
}

}  // namespace flow4d::cpu
