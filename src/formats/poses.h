#pragma once
// Trajectories from odometry: KITTI odometry poses.txt (one 3x4 camera pose per line, row-major) with the
// calibration Tr that takes LiDAR points into the camera frame, and TUM trajectories
// (`timestamp tx ty tz qx qy qz qw` per line). Every pose is checked to be rigid.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace flow4d::io {

using Pose = std::array<double, 16>;  // row-major 4x4

struct TimedPose {
  double time = 0;  // seconds (TUM); the line index for KITTI
  Pose pose{};
};

// Poses of the LiDAR: Tr^-1 * P * Tr for each camera pose P, where Tr comes from `calib_path` (its `Tr:` or
// `Tr_velo_to_cam:` line); identity when `calib_path` is empty.
std::vector<TimedPose> read_kitti_poses(const std::string& path, const std::string& calib_path);
std::vector<TimedPose> read_tum_trajectory(const std::string& path);
Pose read_kitti_calibration(const std::string& path);

// Every pose read is checked with core::check_rigid (core/rigid.h).

Pose multiply(const Pose& a, const Pose& b);
Pose rigid_inverse(const Pose& p);

// Writes a TUM trajectory (for tests and conversion); never replaces a file.
void write_tum_trajectory(const std::string& path, const std::vector<TimedPose>& poses);

}  // namespace flow4d::io
