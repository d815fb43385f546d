#include "formats/poses.h"

#include <cmath>
#include <sstream>

#include "flow4d/error.h"
#include "formats/point_cloud.h"
#include "core/rigid.h"

namespace flow4d::io {

namespace {

const Pose kIdentity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

// The numbers of each non-empty, non-comment line, with the line's number (from 1) for messages.
struct NumericLine {
  size_t line = 0;
  std::vector<double> v;
};

std::vector<NumericLine> numeric_lines(const std::string& path, size_t limit = uint64_t(1) << 30) {
  const std::string text = read_file(path, limit);
  std::vector<NumericLine> out;
  std::istringstream in(text);
  std::string line;
  for (size_t n = 1; std::getline(in, line); ++n) {
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream s(line);
    std::vector<double> v;
    for (std::string tok; s >> tok;) {
      char* end = nullptr;
      const double d = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end)
        throw Error("'" + path + "' line " + std::to_string(n) + ": '" + tok + "' is not a number");
      v.push_back(d);
    }
    out.push_back({n, std::move(v)});
  }
  return out;
}

// "'poses.txt' line 3 (pose 0)": the line to look at, and the pose's index among the file's poses.
std::string pose_at(const std::string& path, size_t line, size_t pose) {
  return "'" + path + "' line " + std::to_string(line) + " (pose " + std::to_string(pose) + ")";
}

Pose from_3x4(const double* v) {
  Pose p = kIdentity;
  for (int i = 0; i < 12; ++i) p[i] = v[i];
  return p;
}

}  // namespace

Pose multiply(const Pose& a, const Pose& b) {
  Pose c{};
  for (int r = 0; r < 4; ++r)
    for (int k = 0; k < 4; ++k)
      for (int col = 0; col < 4; ++col) c[r * 4 + col] += a[r * 4 + k] * b[k * 4 + col];
  return c;
}

Pose rigid_inverse(const Pose& p) {
  Pose q = kIdentity;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) q[r * 4 + c] = p[c * 4 + r];
  for (int r = 0; r < 3; ++r) q[r * 4 + 3] = -(q[r * 4] * p[3] + q[r * 4 + 1] * p[7] + q[r * 4 + 2] * p[11]);
  return q;
}

Pose read_kitti_calibration(const std::string& path) {
  const std::string text = read_file(path, 1 << 20);
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string key;
    s >> key;
    if (key != "Tr:" && key != "Tr_velo_to_cam:") continue;
    double v[12];
    for (double& x : v)
      if (!(s >> x)) throw Error("'" + path + "': " + key + " needs 12 numbers");
    const Pose tr = from_3x4(v);
    core::check_rigid(tr, "'" + path + "' " + key);
    return tr;
  }
  throw Error("'" + path + "' has no 'Tr:' (or 'Tr_velo_to_cam:') line");
}

std::vector<TimedPose> read_kitti_poses(const std::string& path, const std::string& calib_path) {
  const Pose tr = calib_path.empty() ? kIdentity : read_kitti_calibration(calib_path);
  const Pose tr_inv = rigid_inverse(tr);
  std::vector<TimedPose> out;
  for (const auto& [line, v] : numeric_lines(path)) {
    const std::string where = pose_at(path, line, out.size());
    if (v.size() != 12)
      throw Error(where + ": has " + std::to_string(v.size()) + " numbers, a KITTI pose has 12 (a 3x4 matrix)");
    const Pose cam = from_3x4(v.data());
    core::check_rigid(cam, where);
    out.push_back({double(out.size()), multiply(tr_inv, multiply(cam, tr))});
  }
  return out;
}

std::vector<TimedPose> read_tum_trajectory(const std::string& path) {
  std::vector<TimedPose> out;
  for (const auto& [line, v] : numeric_lines(path)) {
    const std::string where = pose_at(path, line, out.size());
    if (v.size() != 8)
      throw Error(where + ": has " + std::to_string(v.size()) + " numbers, a TUM pose has 8 (t tx ty tz qx qy qz qw)");
    // Checked here, on its own line: a NaN time fails every comparison, so the next pose would take the blame.
    if (!std::isfinite(v[0])) throw Error(where + ": the timestamp is NaN or infinite, not a time in seconds");
    const double x = v[4], y = v[5], z = v[6], w = v[7], n = std::sqrt(x * x + y * y + z * z + w * w);
    if (!(std::abs(n - 1) <= core::kRigidTolerance))
      throw Error(where + ": quaternion has norm " + std::to_string(n) + ", not 1");
    const double a = x / n, b = y / n, c = z / n, d = w / n;
    const Pose p = {1 - 2 * (b * b + c * c),
                    2 * (a * b - c * d),
                    2 * (a * c + b * d),
                    v[1],
                    2 * (a * b + c * d),
                    1 - 2 * (a * a + c * c),
                    2 * (b * c - a * d),
                    v[2],
                    2 * (a * c - b * d),
                    2 * (b * c + a * d),
                    1 - 2 * (a * a + b * b),
                    v[3],
                    0,
                    0,
                    0,
                    1};
    core::check_rigid(p, where);
    if (!out.empty() && !(v[0] > out.back().time)) {
      std::ostringstream times;
      times.precision(16);  // microseconds of a Unix time in seconds
      times << v[0] << " after " << out.back().time;
      throw Error(where + ": timestamps must increase (" + times.str() + ")");
    }
    out.push_back({v[0], p});
  }
  return out;
}

void write_tum_trajectory(const std::string& path, const std::vector<TimedPose>& poses) {
  std::ostringstream s;
  s.precision(17);
  s << "# timestamp tx ty tz qx qy qz qw\n";
  for (const auto& [t, p] : poses) {
    // Rotation to quaternion, from the largest diagonal term for stability.
    const double tr = p[0] + p[5] + p[10];
    double q[4];  // x y z w
    if (tr > 0) {
      const double s4 = std::sqrt(tr + 1) * 2;
      q[3] = s4 / 4, q[0] = (p[9] - p[6]) / s4, q[1] = (p[2] - p[8]) / s4, q[2] = (p[4] - p[1]) / s4;
    } else if (p[0] > p[5] && p[0] > p[10]) {
      const double s4 = std::sqrt(1 + p[0] - p[5] - p[10]) * 2;
      q[3] = (p[9] - p[6]) / s4, q[0] = s4 / 4, q[1] = (p[1] + p[4]) / s4, q[2] = (p[2] + p[8]) / s4;
    } else if (p[5] > p[10]) {
      const double s4 = std::sqrt(1 + p[5] - p[0] - p[10]) * 2;
      q[3] = (p[2] - p[8]) / s4, q[0] = (p[1] + p[4]) / s4, q[1] = s4 / 4, q[2] = (p[6] + p[9]) / s4;
    } else {
      const double s4 = std::sqrt(1 + p[10] - p[0] - p[5]) * 2;
      q[3] = (p[4] - p[1]) / s4, q[0] = (p[2] + p[8]) / s4, q[1] = (p[6] + p[9]) / s4, q[2] = s4 / 4;
    }
    s << t << ' ' << p[3] << ' ' << p[7] << ' ' << p[11] << ' ' << q[0] << ' ' << q[1] << ' ' << q[2] << ' ' << q[3]
      << '\n';
  }
  write_new_file(path, s.str());
}

}  // namespace flow4d::io
