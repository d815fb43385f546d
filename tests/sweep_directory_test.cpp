// Directories of sweeps with a trajectory, as users bring them: the same flow as the .h5 log they came
// from, bitwise; pose matching by order and by time; the extrinsic; and every mismatch refused clearly.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include "flow4d/engine.h"
#include "flow4d/error.h"
#include "flow4d/opensceneflow.h"
#include "flow4d/sweeps.h"
#include "formats/point_cloud.h"
#include "formats/poses.h"
#include "synth/lidar_scene.h"
#include "tests/cli_run.h"
#include "tests/error_of.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

namespace fs = std::filesystem;

// A generated log written twice: as PCD (binary_compressed, with a ground field) plus a TUM trajectory,
// and as an .h5 log whose poses are exactly the float32 poses the trajectory reads back as.
struct TwoForms {
  std::string sweeps, tum, log;
};

TwoForms write_scene(const test::ScratchDir& dir, int frames) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = frames;
  o.seed = 7;
  std::vector<io::FrameData> data = synth::make_scene(o);
  TwoForms t{dir / "sweeps", dir / "trajectory.txt", dir / "log.h5"};
  fs::create_directories(t.sweeps);
  std::vector<io::TimedPose> trajectory;
  for (const auto& f : data) {
    io::TimedPose p{double(std::stoull(f.timestamp)) * 1e-9, {}};
    for (int i = 0; i < 16; ++i) p.pose[i] = double(f.pose[i]);
    trajectory.push_back(p);
    io::write_pcd(t.sweeps + "/" + f.timestamp + ".pcd", {f.lidar, f.ground_mask}, io::PcdData::BinaryCompressed);
  }
  io::write_tum_trajectory(t.tum, trajectory);
  const auto back = io::read_tum_trajectory(t.tum);
  for (size_t k = 0; k < data.size(); ++k)
    for (int i = 0; i < 16; ++i) data[k].pose[i] = float(back[k].pose[i]);
  synth::write_log(t.log, data, false);
  return t;
}

SweepOptions tum_options(const TwoForms& t) {
  SweepOptions s;
  s.poses = t.tum;
  s.pose_format = PoseFormat::Tum;
  s.match = PoseMatch::ByTimestamp;
  return s;
}

using test::error_of;

TEST(SweepDirectoryTest, PcdSweepsWithTumPosesGiveTheLogsFlowBitwise) {
  test::ScratchDir dir("sweeps_e2e");
  const TwoForms t = write_scene(dir, 4);
  const auto listing = [&] {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(t.sweeps))
      names.push_back(e.path().filename().string() + ":" + std::to_string(e.file_size()));
    std::sort(names.begin(), names.end());
    return names;
  };
  const auto before = listing();
  SweepDirectory sweeps(t.sweeps, tum_options(t));
  OpenSceneFlowLog log(t.log);
  ASSERT_EQ(sweeps.size(), log.size());
  Engine engine(Model::untrained(3), {.backend = Backend::Cpu});
  MemorySink a, b;
  predict_log(engine, sweeps, a);
  predict_log(engine, log, b);
  ASSERT_EQ(a.predictions.size(), 3u);
  for (size_t i = 0; i < a.predictions.size(); ++i) {
    EXPECT_EQ(a.predictions[i].timestamp, b.predictions[i].timestamp);
    EXPECT_EQ(a.predictions[i].flow, b.predictions[i].flow) << "frame " << i;
    EXPECT_EQ(a.predictions[i].is_dynamic, b.predictions[i].is_dynamic);
  }
  EXPECT_EQ(listing(), before) << "nothing in the input directory is written";
}

TEST(SweepDirectoryTest, PosesMatchByOrderAndByTime) {
  test::ScratchDir dir("sweeps_match");
  const TwoForms t = write_scene(dir, 3);
  SweepOptions s = tum_options(t);
  s.match = PoseMatch::ByOrder;
  const Frame by_order = SweepDirectory(t.sweeps, s).read(2);
  const Frame by_time = SweepDirectory(t.sweeps, tum_options(t)).read(2);
  EXPECT_EQ(by_order.pose, by_time.pose);
  EXPECT_EQ(by_order.pose, OpenSceneFlowLog(t.log).read(2).pose);

  // One pose fewer than sweeps: by order that is an error; by time the missing one is too far away.
  auto tr = io::read_tum_trajectory(t.tum);
  tr.pop_back();
  io::write_tum_trajectory(dir / "short.txt", tr);
  s.poses = dir / "short.txt";
  EXPECT_NE(error_of([&] { SweepDirectory(t.sweeps, s); }).find("has 2 poses for 3 sweeps"), std::string::npos);
  SweepOptions st = tum_options(t);
  st.poses = s.poses;
  EXPECT_NE(error_of([&] { SweepDirectory(t.sweeps, st); }).find("no pose within 0.02"), std::string::npos);
  st.match_tolerance_s = 0.5;  // frames are 0.1 s apart: the nearest earlier pose is accepted
  EXPECT_EQ(SweepDirectory(t.sweeps, st).size(), 3u);
}

TEST(SweepDirectoryTest, GroundExtrinsicAndBadDirectories) {
  test::ScratchDir dir("sweeps_misc");
  const TwoForms t = write_scene(dir, 2);
  SweepOptions s = tum_options(t);
  s.ground = GroundSource::None;
  EXPECT_TRUE(SweepDirectory(t.sweeps, s).read(0).ground.empty());

  // A sensor 1.8 m above the vehicle origin: points move up, poses follow, the world stays put.
  const Frame plain = SweepDirectory(t.sweeps, tum_options(t)).read(1);
  SweepOptions up = tum_options(t);
  up.extrinsic[11] = 1.8f;
  const Frame moved = SweepDirectory(t.sweeps, up).read(1);
  ASSERT_EQ(moved.size(), plain.size());
  for (size_t i = 0; i < plain.size(); i += 97) {
    EXPECT_NEAR(moved.points[3 * i + 2], plain.points[3 * i + 2] + 1.8f, 1e-5);
    for (int r = 0; r < 3; ++r) {
      auto world = [&](const Frame& f) {
        double w = f.pose[r * 4 + 3];
        for (int c = 0; c < 3; ++c) w += double(f.pose[r * 4 + c]) * f.points[3 * i + c];
        return w;
      };
      EXPECT_NEAR(world(moved), world(plain), 1e-3);
    }
  }
  up.extrinsic[0] = 2;  // not rigid
  EXPECT_NE(error_of([&] { SweepDirectory(t.sweeps, up); }).find("extrinsic"), std::string::npos);

  fs::create_directories(dir / "bins");
  io::write_kitti_bin(dir / "bins/000000.bin", {{1, 2, 3}, {}});
  io::write_kitti_bin(dir / "bins/000001.bin", {{1, 2, 3}, {}});
  std::ofstream(dir / "kitti.txt") << "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 1\n";
  SweepOptions k;
  k.poses = dir / "kitti.txt";
  EXPECT_NE(error_of([&] { SweepDirectory(dir / "bins", k).read(0); }).find("has no 'ground' field"),
            std::string::npos);
  k.ground = GroundSource::None;
  EXPECT_EQ(SweepDirectory(dir / "bins", k).read(1).pose[11], 1.0f);
  k.match = PoseMatch::ByTimestamp;  // "000001" is a time in seconds, 1 s apart from the poses' indices 0, 1
  EXPECT_EQ(SweepDirectory(dir / "bins", k).size(), 2u);
  io::write_kitti_bin(dir / "bins/1234567890123456789012345.bin", {{1, 2, 3}, {}});  // nanoseconds beyond 64 bits
  EXPECT_NE(error_of([&] { SweepDirectory(dir / "bins", k); }).find("no pose within"), std::string::npos);
  fs::remove(dir / "bins/1234567890123456789012345.bin");

  io::write_ply(dir / "bins/000002.ply", {{1, 2, 3}, {}}, false);
  EXPECT_NE(error_of([&] { SweepDirectory(dir / "bins", k); }).find("mixes"), std::string::npos);
  fs::create_directories(dir / "empty");
  EXPECT_NE(error_of([&] { SweepDirectory(dir / "empty", k); }).find("holds no .bin, .pcd or .ply"), std::string::npos);
  EXPECT_NE(error_of([&] { SweepDirectory(dir / "nowhere", k); }).find("is not a directory"), std::string::npos);
  k.poses.clear();
  EXPECT_NE(error_of([&] { SweepDirectory(t.sweeps, k); }).find("need a trajectory"), std::string::npos);
}

// Points far above the range (a sensor-frame log given to weights expecting another frame) get a warning.
TEST(SweepDirectoryTest, MostPointsOutsideTheRangeWarn) {
  test::ScratchDir dir("sweeps_range");
  const TwoForms t = write_scene(dir, 2);
  SweepOptions up = tum_options(t);
  up.extrinsic[11] = 5.0f;
  SweepDirectory sweeps(t.sweeps, up);
  Engine engine(Model::untrained(2), {.backend = Backend::Cpu});
  const Frame a = sweeps.read(0), b = sweeps.read(1);
  const std::vector<FrameView> w = {a.view(), b.view()};
  const Prediction p = engine.predict(w);
  ASSERT_FALSE(p.warnings.empty());
  EXPECT_NE(p.warnings.back().find("inside the model's range"), std::string::npos) << p.warnings.back();
  const Frame c = SweepDirectory(t.sweeps, tum_options(t)).read(0),
              d = SweepDirectory(t.sweeps, tum_options(t)).read(1);
  const std::vector<FrameView> w2 = {c.view(), d.view()};
  EXPECT_TRUE(engine.predict(w2).warnings.empty());
}

using test::CliRun;
CliRun flow4d_cli(const std::string& args) { return test::run_cli(args); }

TEST(SweepDirectoryTest, InferOnADirectoryEqualsInferOnTheLog) {
  test::ScratchDir dir("sweeps_cli");
  const TwoForms t = write_scene(dir, 3);
  const std::string common = " --untrained --num-frames 3 --backend cpu --input ";
  const CliRun a = flow4d_cli("infer" + common + t.sweeps + " --poses " + t.tum +
                              " --pose-format tum --match timestamp --output " + (dir / "a.h5"));
  ASSERT_EQ(a.status, 0) << a.out;
  const CliRun b = flow4d_cli("infer" + common + t.log + " --output " + (dir / "b.h5"));
  ASSERT_EQ(b.status, 0) << b.out;
  OpenSceneFlowLog log(t.log);
  for (size_t i = 0; i + 1 < log.size(); ++i) {
    const FlowFrame x = read_flow_frame(dir / "a.h5", log.timestamp(i)),
                    y = read_flow_frame(dir / "b.h5", log.timestamp(i));
    EXPECT_EQ(x.flow, y.flow) << "frame " << i;
    EXPECT_EQ(x.is_dynamic, y.is_dynamic);
  }
  const CliRun no_poses = flow4d_cli("infer" + common + t.sweeps + " --output " + (dir / "c.h5"));
  EXPECT_EQ(no_poses.status, 1);
  EXPECT_NE(no_poses.out.find("need a trajectory (--poses FILE)"), std::string::npos) << no_poses.out;
  const CliRun poses_for_log =
      flow4d_cli("infer" + common + t.log + " --poses " + t.tum + " --output " + (dir / "d.h5"));
  EXPECT_EQ(poses_for_log.status, 1);
  EXPECT_NE(poses_for_log.out.find("--poses is for a directory"), std::string::npos) << poses_for_log.out;
  const CliRun bad_extrinsic = flow4d_cli("infer" + common + t.sweeps + " --poses " + t.tum +
                                          " --pose-format tum --extrinsic '1 0 0' --output " + (dir / "e.h5"));
  EXPECT_EQ(bad_extrinsic.status, 1);
  EXPECT_NE(bad_extrinsic.out.find("--extrinsic needs 16 numbers"), std::string::npos) << bad_extrinsic.out;
  EXPECT_FALSE(fs::exists(dir / "e.h5"));
}

}  // namespace
}  // namespace flow4d
