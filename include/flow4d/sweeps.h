#pragma once
// A directory of LiDAR sweeps (KITTI .bin, PCD or PLY files) with the poses of a trajectory file, as a
// FrameSource: the input of users with their own sensor and odometry. Part of flow4d::tools.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "flow4d/frame.h"
#include "flow4d/log.h"
#include "flow4d/export.h"

namespace flow4d {

enum class PoseFormat {
  Kitti,  // KITTI odometry poses.txt: one 3x4 camera pose per line; with a calibration, taken to the LiDAR
  Tum,    // TUM: `timestamp tx ty tz qx qy qz qw` per line (the pose of the sensor in the world)
};
FLOW4D_API PoseFormat pose_format_from_string(const std::string& name);  // "kitti", "tum"

enum class PoseMatch {
  ByOrder,      // the i-th sweep (in file-name order) takes the i-th pose; the counts must be equal
  ByTimestamp,  // each sweep takes the pose nearest its timestamp, which must be within the tolerance
};

enum class GroundSource {
  File,  // a `ground` field of each PCD/PLY sweep (non-zero = ground); a sweep without one is an error
  None,  // no ground mask: every point goes through the model
};

struct FLOW4D_API SweepOptions {
  std::string poses;  // the trajectory file (required)
  PoseFormat pose_format = PoseFormat::Kitti;
  std::string calib;  // KITTI calib.txt with `Tr:` (LiDAR -> camera); empty: poses are the LiDAR's
  PoseMatch match = PoseMatch::ByOrder;
  // By timestamp: a sweep's timestamp is its file name's stem, in seconds ("1634567890.123456"), or in
  // nanoseconds when the stem is an integer of 16 or more digits.
  double match_tolerance_s = 0.02;
  // Sensor -> vehicle (row-major 4x4): points are moved into the vehicle frame and poses follow, so the
  // world stays where it was. Identity: points are used as the files store them.
  std::array<float, 16> extrinsic = kIdentityPose;
  GroundSource ground = GroundSource::File;
};

class FLOW4D_API SweepDirectory final : public FrameSource {
 public:
  // Lists the sweeps (every .bin, .pcd, .ply file, sorted by name, numerically where the names are numbers)
  // and reads and matches the poses. Throws flow4d::Error on an empty directory, mixed or unknown files,
  // a pose that is not rigid, or counts or timestamps that do not match.
  SweepDirectory(const std::string& dir, const SweepOptions& options);
  ~SweepDirectory() override;
  size_t size() const override;
  std::string timestamp(size_t index) const override;  // the file's stem
  Frame read(size_t index) override;
  std::string name() const override;
  std::vector<std::string> files() const override;  // the directory, its sweeps, the poses and calibration
  const std::string& file(size_t index) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One flow file per prediction in a directory: <timestamp>_flow.npy (float32 N x 3) and
// <timestamp>_dynamic.npy (bool N), as numpy reads them. Written into a temporary directory beside `dir`
// and moved to `dir` by commit(); an existing `dir` is replaced only with `force`, and one of `inputs`
// (the input directory, FrameSource::files()) never. A timestamp that is not a plain file name is refused.
class FLOW4D_API NpyFlowSink final : public FlowSink {
 public:
  NpyFlowSink(const std::string& dir, bool force = false, const std::vector<std::string>& inputs = {});
  ~NpyFlowSink() override;  // without commit(): removes the temporary directory
  void write(const Prediction& prediction) override;
  void commit() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One sweep file (.bin, .pcd, .ply) as a frame at the identity pose, its ground field as the mask.
FLOW4D_API Frame read_sweep_file(const std::string& path);

}  // namespace flow4d
