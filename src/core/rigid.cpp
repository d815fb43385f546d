#include "core/rigid.h"

#include <algorithm>
#include <cmath>

#include "flow4d/error.h"

namespace flow4d::core {

void check_rigid(const std::array<double, 16>& p, const std::string& where, double tolerance) {
  for (double v : p)
    if (!std::isfinite(v)) throw Error(where + ": pose is not finite");
  const double bottom = std::max({std::abs(p[12]), std::abs(p[13]), std::abs(p[14]), std::abs(p[15] - 1)});
  if (bottom > tolerance) throw Error(where + ": pose's bottom row is not 0 0 0 1");
  double worst = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += p[k * 4 + i] * p[k * 4 + j];
      worst = std::max(worst, std::abs(d - (i == j)));
    }
  const double det =
      p[0] * (p[5] * p[10] - p[6] * p[9]) - p[1] * (p[4] * p[10] - p[6] * p[8]) + p[2] * (p[4] * p[9] - p[5] * p[8]);
  if (worst > tolerance || std::abs(det - 1) > tolerance)
    throw Error(where + ": pose is not rigid (|R^T R - I| up to " + std::to_string(worst) + ", det " +
                std::to_string(det) + "; tolerance " + std::to_string(tolerance) + ")");
}

void check_rigid(const std::array<float, 16>& pose, const std::string& where, double tolerance) {
  std::array<double, 16> p;
  for (int i = 0; i < 16; ++i) p[i] = double(pose[i]);
  check_rigid(p, where, tolerance);
}

}  // namespace flow4d::core
