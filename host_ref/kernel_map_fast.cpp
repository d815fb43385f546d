#include "host_ref/kernel_map_fast.h"

#include <algorithm>
#include <bit>

#include "host_ref/occupancy_bitmap.h"
#include "host_ref/primitives.h"

namespace flow4d::ref {

namespace {

// Keys -> rows, open addressing over a power-of-two table of at least twice the keys.
class RowHash {
 public:
  explicit RowHash(const std::vector<uint32_t>& keys)
      : mask_(std::bit_ceil(std::max<size_t>(16, 2 * keys.size())) - 1), keys_(mask_ + 1, kNoKey), rows_(mask_ + 1, -1) {
    for (size_t i = 0; i < keys.size(); ++i) {
      uint32_t slot = hash_key(keys[i]) & mask_;
      while (keys_[slot] != kNoKey) slot = (slot + 1) & mask_;
      keys_[slot] = keys[i];
      rows_[slot] = int32_t(i);
    }
  }
  int32_t find(uint32_t key) const {
    for (uint32_t slot = hash_key(key) & mask_;; slot = (slot + 1) & mask_) {
      if (keys_[slot] == key) return rows_[slot];
      if (keys_[slot] == kNoKey) return -1;
    }
  }

 private:
  uint32_t mask_;
  std::vector<uint32_t> keys_;
  std::vector<int32_t> rows_;
};

}  // namespace

KernelMap submanifold_map_fast(const SiteSet& sites, const KernelShape& kernel) {
  check_submanifold_kernel(kernel);
  const RowHash rows(sites.keys);
  KernelMap m{uint32_t(sites.size()), uint32_t(kernel.volume()), {}};
  m.table.assign(size_t(m.n_out) * m.K, -1);
  const uint32_t centre = (m.K - 1) / 2;
  std::vector<Coord> step(centre);
  for (uint32_t k = 0; k < centre; ++k) {
    const Coord r = offset_of(int32_t(k), kernel);
    step[k] = {r.x - kernel.k[0] / 2, r.y - kernel.k[1] / 2, r.z - kernel.k[2] / 2, r.t - kernel.k[3] / 2};
  }
  const int64_t n = int64_t(m.n_out);
  int32_t* table = m.table.data();
#pragma omp parallel for schedule(static)
  for (int64_t o = 0; o < n; ++o) {
    const Coord c = sites.coord(size_t(o));
    table[o * m.K + centre] = int32_t(o);
    for (uint32_t k = 0; k < centre; ++k) {
      const Coord nb{c.x + step[k].x, c.y + step[k].y, c.z + step[k].z, c.t + step[k].t};
      if (!sites.grid.contains(nb)) continue;
      const int32_t j = rows.find(key_of(nb, sites.grid));
      if (j < 0) continue;
      table[o * m.K + k] = j;
      table[int64_t(j) * m.K + (m.K - 1 - k)] = int32_t(o);
    }
  }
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

}  // namespace flow4d::ref
