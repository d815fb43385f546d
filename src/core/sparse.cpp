#include "core/sparse.h"

#include <algorithm>

#include "flow4d/error.h"

namespace flow4d::core {

void check_grid(const Grid& g) {
  if (g.x == 0 || g.y == 0 || g.z == 0 || g.t == 0) throw Error("grid has an empty dimension");
  if (g.volume() >= kNoKey)
    throw Error("grid " + std::to_string(g.x) + " x " + std::to_string(g.y) + " x " + std::to_string(g.z) + " x " +
                std::to_string(g.t) + " has more cells than 32-bit keys can address");
}

std::string KernelShape::str() const {
  return "(" + std::to_string(k[0]) + "," + std::to_string(k[1]) + "," + std::to_string(k[2]) + "," +
         std::to_string(k[3]) + ")";
}

SiteSet site_set_from_coords(const std::vector<Coord>& coords, const Grid& grid) {
  check_grid(grid);
  SiteSet s{grid, {}};
  s.keys.reserve(coords.size());
  for (const Coord& c : coords) {
    if (!grid.contains(c))
      throw Error("site (" + std::to_string(c.x) + ", " + std::to_string(c.y) + ", " + std::to_string(c.z) + ", " +
                  std::to_string(c.t) + ") is outside the grid " + std::to_string(grid.x) + " x " +
                  std::to_string(grid.y) + " x " + std::to_string(grid.z) + " x " + std::to_string(grid.t));
    s.keys.push_back(key_of(c, grid));
  }
  std::sort(s.keys.begin(), s.keys.end());
  s.keys.erase(std::unique(s.keys.begin(), s.keys.end()), s.keys.end());
  return s;
}

}  // namespace flow4d::core
