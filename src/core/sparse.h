#pragma once
// The sparse 4D tensor vocabulary of every layer above: the CPU definitions, the executors and the model (docs/model.md §4,
// docs/principles.md principle 3): grids, linear keys, site sets, kernel shapes and kernel maps.
#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace flow4d::core {

// Feature rows: one row per site or point, channels along the row.
using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Coord {
  int32_t x = 0, y = 0, z = 0, t = 0;
  bool operator==(const Coord&) const = default;
};

// Grid dimensions of one level: X x Y x Z x T.
struct Grid {
  uint32_t x = 1, y = 1, z = 1, t = 1;
  uint64_t volume() const { return uint64_t(x) * y * z * t; }
  bool contains(const Coord& c) const {
    return c.x >= 0 && c.y >= 0 && c.z >= 0 && c.t >= 0 && uint32_t(c.x) < x && uint32_t(c.y) < y &&
           uint32_t(c.z) < z && uint32_t(c.t) < t;
  }
  bool operator==(const Grid&) const = default;
};

// Reserved key: an empty hash slot, a dropped point. No site can have it (grids are checked).
inline constexpr uint32_t kNoKey = 0xFFFFFFFFu;

// Throws flow4d::Error unless every key of the grid fits below kNoKey.
void check_grid(const Grid& g);

// key = ((x * Y + y) * Z + z) * T + t: sorting keys sorts sites by (x, y, z, t).
inline uint32_t key_of(const Coord& c, const Grid& g) {
  return ((uint32_t(c.x) * g.y + uint32_t(c.y)) * g.z + uint32_t(c.z)) * g.t + uint32_t(c.t);
}
inline Coord coord_of(uint32_t key, const Grid& g) {
  Coord c;
  c.t = int32_t(key % g.t);
  key /= g.t;
  c.z = int32_t(key % g.z);
  key /= g.z;
  c.y = int32_t(key % g.y);
  c.x = int32_t(key / g.y);
  return c;
}

// Sites of one level in canonical order: unique keys, ascending.
struct SiteSet {
  Grid grid;
  std::vector<uint32_t> keys;
  size_t size() const { return keys.size(); }
  Coord coord(size_t i) const { return coord_of(keys[i], grid); }
};

// Builds a canonical site set from coordinates (duplicates collapse). Coordinates outside the grid are
// an error naming the first offender.
SiteSet site_set_from_coords(const std::vector<Coord>& coords, const Grid& grid);

// Kernel (or stride) extent per axis (x, y, z, t).
struct KernelShape {
  std::array<int32_t, 4> k = {1, 1, 1, 1};
  int32_t volume() const { return k[0] * k[1] * k[2] * k[3]; }
  bool operator==(const KernelShape&) const = default;
  std::string str() const;
};

// Offset index k is row-major over the kernel dims, last (t) fastest.
inline Coord offset_of(int32_t index, const KernelShape& s) {
  Coord r;
  r.t = index % s.k[3];
  index /= s.k[3];
  r.z = index % s.k[2];
  index /= s.k[2];
  r.y = index % s.k[1];
  r.x = index / s.k[1];
  return r;
}

// A dense out -> in table: table[o * K + k] is the input row that output row o reads through offset k,
// or -1 where that neighbour does not exist.
struct KernelMap {
  uint32_t n_out = 0;
  uint32_t K = 0;
  std::vector<int32_t> table;
  int32_t at(uint32_t o, uint32_t k) const { return table[size_t(o) * K + k]; }
};

}  // namespace flow4d::core
