// Where frames come from, for `infer` and `convert`.
#include "input_options.h"

#include <filesystem>
#include <sstream>

#include "flow4d/error.h"
#include "flow4d/opensceneflow.h"
#include "flow4d/sweeps.h"

namespace flow4d::cli {

void add_input_options(CLI::App* sub, InputOptions& o) {
  sub->add_option("--input", o.input, "OpenSceneFlow .h5 log, or a directory of .bin/.pcd/.ply sweeps (with --poses)");
  sub->add_option("--poses", o.poses, "sweep directories: the trajectory file");
  sub->add_option("--pose-format", o.pose_format, "kitti (poses.txt, 3x4 per line) or tum (t tx ty tz qx qy qz qw)")
      ->check(CLI::IsMember({"kitti", "tum"}))
      ->capture_default_str();
  sub->add_option("--calib", o.calib, "KITTI calib.txt whose Tr takes LiDAR points to the camera (kitti poses)");
  sub->add_option("--match", o.match, "sweeps to poses: order, or timestamp (file names are times)")
      ->check(CLI::IsMember({"order", "timestamp"}))
      ->capture_default_str();
  sub->add_option("--match-tolerance", o.match_tolerance, "--match timestamp: the largest time difference, s")
      ->capture_default_str();
  sub->add_option("--ground", o.ground,
                  "file: the input's ground mask (.h5 ground_mask, a sweep's 'ground' field); auto: "
                  "computed by line fits on the device; none: no ground points")
      ->check(CLI::IsMember({"file", "auto", "none"}))
      ->capture_default_str();
  sub->add_option("--ground-z", o.ground_z,
                  "--ground auto: the ground's height at the points' origin, m (default -1.73, a roof "
                  "sensor's frame; 0 for vehicle-frame points such as Argoverse 2 sweeps)");
  sub->add_option("--extrinsic", o.extrinsic, "sensor -> vehicle transform: 16 numbers, row-major 4x4");
  sub->add_option("--z-offset", o.z_offset,
                  "sensor height above the vehicle frame's origin, m (a translation along z)");
}

GroundMode ground_mode(const InputOptions& o) {
  return o.ground == "auto" ? GroundMode::Auto : o.ground == "none" ? GroundMode::None : GroundMode::Given;
}

std::vector<std::string> input_files(const InputOptions& o) { return {o.input, o.poses, o.calib}; }

std::unique_ptr<FrameSource> open_frames(const InputOptions& o) {
  std::error_code ec;
  if (!std::filesystem::is_directory(o.input, ec)) {
    if (!o.poses.empty())
      throw Error("--poses is for a directory of sweeps; '" + o.input + "' is a file (an .h5 log carries its poses)");
    return std::make_unique<OpenSceneFlowLog>(o.input);
  }
  SweepOptions s;
  s.poses = o.poses;
  s.pose_format = pose_format_from_string(o.pose_format);
  s.calib = o.calib;
  s.match = o.match == "timestamp" ? PoseMatch::ByTimestamp : PoseMatch::ByOrder;
  s.match_tolerance_s = o.match_tolerance;
  s.ground = o.ground == "file" ? GroundSource::File : GroundSource::None;  // auto: computed by the engine
  if (!o.extrinsic.empty()) {
    std::istringstream in(o.extrinsic);
    for (float& v : s.extrinsic)
      if (!(in >> v)) throw Error("--extrinsic needs 16 numbers (a row-major 4x4), got '" + o.extrinsic + "'");
    std::string rest;
    if (in >> rest) throw Error("--extrinsic needs 16 numbers, got more: '" + o.extrinsic + "'");
  }
  if (o.z_offset != 0) s.extrinsic[11] += float(o.z_offset);
  return std::make_unique<SweepDirectory>(o.input, s);
}

}  // namespace flow4d::cli
