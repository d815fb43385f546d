#include "host_ref/kernel_map_fast.h"

#include <bit>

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

}  // namespace flow4d::ref
