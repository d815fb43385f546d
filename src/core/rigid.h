#pragma once
// The one rule for poses the engine accepts: finite, bottom row 0 0 0 1, and an orthonormal rotation with
// determinant +1, each within a tolerance (float32 poses carry about 1e-7 of rounding).
#include <array>
#include <string>

namespace flow4d::core {

inline constexpr double kRigidTolerance = 1e-3;

// Throws flow4d::Error beginning with `where` unless `pose` (row-major 4x4) is rigid within `tolerance`
// (largest entry of |R^T R - I|, |det R - 1|, and the bottom row's distance from 0 0 0 1).
void check_rigid(const std::array<double, 16>& pose, const std::string& where, double tolerance = kRigidTolerance);
void check_rigid(const std::array<float, 16>& pose, const std::string& where, double tolerance = kRigidTolerance);

}  // namespace flow4d::core
