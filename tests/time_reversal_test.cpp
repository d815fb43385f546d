// Windows read backwards in time (`flow4d train --reverse-time`): the backward labels of a hand-built
// scene whose motions are known in closed form, the window's frame order, the sample a reversed window
// makes, the generator's logs meeting what the labels assume, and runs refusing logs that cannot reverse.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <string>

#include "flow4d/error.h"
#include "io/safetensors.h"
#include "formats/h5log.h"
#include "synth/lidar_scene.h"
#include "tests/scratch_dir.h"
#include "train/sample.h"
#include "train/time_reversal.h"
#include "train/trainer.h"

namespace flow4d {
namespace {

// A planar rigid pose: x, y, heading (radians), as the generator's ego and bodies move.
Eigen::Matrix4d planar(double x, double y, double heading) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  m(0, 3) = x;
  m(1, 3) = y;
  return m;
}
Eigen::Vector3d apply(const Eigen::Matrix4d& m, const Eigen::Vector3d& p) {
  return m.topLeftCorner<3, 3>() * p + m.topRightCorner<3, 1>();
}

// Frame f of the scene: the ego at ego(f), one body (instance 7) at body(f) in the world, static points.
struct Scene {
  static Eigen::Matrix4d ego(int f) { return planar(1.1 * f, 0.2 * f, 0.03 * f); }
  static Eigen::Matrix4d body(int f) { return planar(10 + 1.5 * f, -3 + 0.25 * f, 0.1 + 0.06 * f); }
  // Where a point of frame f (its ego coordinates) of the body (or of the static world) is at frame g.
  static Eigen::Vector3d moved(const Eigen::Vector3d& p, int f, int g, bool on_body) {
    const Eigen::Vector3d w = apply(ego(f), p);
    const Eigen::Vector3d w2 = on_body ? apply(body(g) * body(f).inverse(), w) : w;
    return apply(ego(g).inverse(), w2);
  }
};

void add_point(io::FrameData& fr, const Eigen::Vector3d& world, int f, int32_t instance, bool has_next) {
  const Eigen::Vector3d p = apply(Scene::ego(f).inverse(), world);
  for (int c = 0; c < 3; ++c) fr.lidar.push_back(float(p[c]));
  fr.ground_mask.push_back(0);
  fr.instance.push_back(instance);
  fr.flow_category_indices.push_back(instance ? 19 : 0);
  fr.flow_is_valid.push_back(has_next ? 1 : 0);
  const Eigen::Vector3d q = has_next ? Scene::moved(p, f, f + 1, instance == 7) : p;
  for (int c = 0; c < 3; ++c) fr.flow.push_back(float(q[c] - p[c]));
}

// Four frames. The body's points differ from frame to frame (another part of its surface each time, as a
// scan would see it); instance 9 is only in the last two frames and instance 11 is a line in frame 2.
train::LogFrames hand_built_log() {
  train::LogFrames log{"hand-built", {}};
  for (int f = 0; f < 4; ++f) {
    io::FrameData fr;
    fr.timestamp = std::to_string(f);
    const Eigen::Matrix4d pose = Scene::ego(f);
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) fr.pose[r * 4 + c] = float(pose(r, c));
    const bool has_next = f + 1 < 4;
    for (int i = 0; i < 40; ++i)
      add_point(fr, {-20.0 + 1.3 * i, (i % 2 ? 8.0 : -9.0) + 0.1 * (i % 5), 0.5 + 0.05 * (i % 7)}, f, 0, has_next);
    for (int i = 0; i < 24; ++i) {
      const Eigen::Vector3d local(-2.0 + 0.17 * i + 0.05 * f, (i % 3 - 1) * 0.8, 0.3 + 0.1 * ((i + f) % 4));
      add_point(fr, apply(Scene::body(f), local), f, 7, has_next);
    }
    if (f >= 2)  // static, but new: nothing in the frame before says how it moved
      for (int i = 0; i < 6; ++i) add_point(fr, {5.0 + i, 12.0 + 0.3 * (i % 3), 1.0 + 0.2 * (i % 2)}, f, 9, has_next);
    for (int i = 0; i < 5; ++i)  // collinear in frame 2 (a rotation about that line is free), a plane otherwise
      add_point(fr, {-5.0 + 0.4 * i, 15.0, 1.0 + (f == 2 ? 0.0 : 0.2 * (i % 2))}, f, 11, has_next);
    if (!has_next) fr.flow.clear(), fr.flow_is_valid.clear();  // a last frame has no flow (its ids stay)
    log.frames.push_back(std::move(fr));
  }
  return log;
}

TEST(TimeReversal, BackwardLabelsAreEachBodysMotionToThePreviousFrame) {
  const train::LogFrames log = hand_built_log();
  for (size_t k : {1u, 2u, 3u}) {
    const io::FrameData back = train::backward_truth(log, k);
    const io::FrameData& now = log.frames[k];
    ASSERT_EQ(back.flow.size(), now.lidar.size());
    double worst = 0;
    size_t checked = 0;
    for (size_t i = 0; i < now.points(); ++i) {
      const int32_t id = now.instance[i];
      const bool known = id == 0 || id == 7 || (id == 9 && k == 3) || (id == 11 && k != 3);
      EXPECT_EQ(back.flow_is_valid[i], known ? 1 : 0) << "frame " << k << " point " << i << " instance " << id;
      if (!known) continue;
      const Eigen::Vector3d p(now.lidar[3 * i], now.lidar[3 * i + 1], now.lidar[3 * i + 2]);
      const Eigen::Vector3d expected = Scene::moved(p, int(k), int(k) - 1, id == 7) - p;
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(back.flow[3 * i + c]) - expected[c]));
      ++checked;
    }
    EXPECT_LT(worst, 1e-4) << "frame " << k;
    EXPECT_GT(checked, 60u);
  }
}

// No label where the log does not vouch for one: a point whose forward flow it marks invalid, a point that
// is not finite, and bodies whose ids were swapped between two frames (each would move by the other's
// motion: moved back, they land metres from where they were).
TEST(TimeReversal, NoLabelWithoutGroundForIt) {
  train::LogFrames log = hand_built_log();
  io::FrameData& now = log.frames[2];
  now.flow_is_valid[0] = 0;
  now.lidar[3] = std::nanf("");
  for (int32_t& id : now.instance) id = id == 7 ? 9 : id == 9 ? 7 : id;
  const io::FrameData back = train::backward_truth(log, 2);
  EXPECT_EQ(back.flow_is_valid[0], 0) << "the log marks its forward flow invalid";
  EXPECT_EQ(back.flow_is_valid[1], 0) << "not a finite point";
  EXPECT_EQ(back.flow_is_valid[2], 1);
  for (size_t i = 0; i < now.points(); ++i)
    if (now.instance[i] == 9 || now.instance[i] == 7) {  // braced: EXPECT_EQ is an if-else of its own
      EXPECT_EQ(back.flow_is_valid[i], 0) << "point " << i << " swapped id";
    }
}

TEST(TimeReversal, TheWindowRunsBackwardsAndClampsAtTheLogsEnd) {
  EXPECT_EQ(train::reversed_window_indices(1, 2, 6), (std::vector<size_t>{1, 0}));
  EXPECT_EQ(train::reversed_window_indices(2, 5, 6), (std::vector<size_t>{5, 4, 3, 2, 1}));
  EXPECT_EQ(train::reversed_window_indices(4, 5, 6), (std::vector<size_t>{5, 5, 5, 4, 3}));
  EXPECT_THROW(train::reversed_window_indices(0, 5, 6), Error) << "frame 0 has no previous frame";
  EXPECT_THROW(train::reversed_window_indices(6, 5, 6), Error);
  const train::LogFrames log = hand_built_log();
  EXPECT_THROW(train::backward_truth(log, 0), Error);
  EXPECT_THROW(train::backward_truth(log, 4), Error);
  EXPECT_TRUE(train::can_reverse(log, 0));
  EXPECT_FALSE(train::can_reverse(log, 3)) << "the last frame has no successor";
  synth::SceneOptions so = synth::SceneOptions::tiny();
  so.frames = 3;
  const train::LogFrames generated{"generated", synth::make_scene(so)};
  EXPECT_TRUE(train::can_reverse(generated, 0));
  EXPECT_FALSE(train::can_reverse(generated, 1)) << "a generated log's last frame has no instance ids";
}

// The reversed sample of target t is the pair (t + 1 -> t): its pc0 is frame t + 1, its ego motion the
// inverse of the forward sample's, static points have no residual and the body's is its backward motion.
TEST(TimeReversal, AReversedSampleIsThePairTheOtherWay) {
  const train::LogFrames log = hand_built_log();
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  const train::TrainSample forward = train::make_sample(log, 1, cfg, train::Augmentation::none());
  const train::TrainSample reversed = train::make_sample(log, 1, cfg, train::Augmentation{0, false, true});
  EXPECT_EQ(forward.input.pc0_points, log.frames[1].points());
  ASSERT_EQ(reversed.input.pc0_points, log.frames[2].points());
  const Eigen::Matrix4d fwd = Scene::ego(2).inverse() * Scene::ego(1);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(reversed.input.pc0_to_pc1.m[r][c], fwd.inverse()(r, c), 1e-6);
  double static_worst = 0, body_worst = 0, body_least = 1e9;
  size_t static_checked = 0, body_checked = 0;
  for (size_t j = 0; j < reversed.input.pc0_kept.size(); ++j) {
    const uint32_t i = reversed.input.pc0_kept[j];
    const int32_t id = log.frames[2].instance[i];
    if (!reversed.valid[j]) continue;
    const Eigen::Vector3d res = reversed.gt_residual.row(Eigen::Index(j)).cast<double>().transpose();
    if (id == 0) static_worst = std::max(static_worst, res.norm()), ++static_checked;
    if (id != 7) continue;
    ++body_checked;
    const Eigen::Vector3d p(log.frames[2].lidar[3 * i], log.frames[2].lidar[3 * i + 1], log.frames[2].lidar[3 * i + 2]);
    const Eigen::Vector3d expected = Scene::moved(p, 2, 1, true) - Scene::moved(p, 2, 1, false);
    body_worst = std::max(body_worst, (res - expected).norm());
    body_least = std::min(body_least, res.norm());
  }
  EXPECT_EQ(static_checked, 40u);
  EXPECT_EQ(body_checked, 24u);
  EXPECT_LT(static_worst, 1e-4);
  EXPECT_LT(body_worst, 1e-4);
  EXPECT_GT(body_least, 0.5) << "the body moves about 1.5 m a frame against the ego's 1.1";
}

// What the labels assume of a generated log: points of no instance move by the ego motion alone, and every
// body seen in two frames in a row is rigid (its points get a backward label).
class GeneratedLogs : public ::testing::TestWithParam<bool> {};

TEST_P(GeneratedLogs, MeetWhatTheLabelsAssume) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 3;
  o.seed = 4;
  o.variety = GetParam();  // the training logs' movers: walkers, turning and braking vehicles
  o.either_side = GetParam();
  train::LogFrames log{"generated", synth::make_scene(o)};
  const io::FrameData& f0 = log.frames[0];
  Eigen::Matrix4d p0, p1;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) p0(r, c) = f0.pose[r * 4 + c], p1(r, c) = log.frames[1].pose[r * 4 + c];
  double worst = 0;
  size_t still = 0;
  for (size_t i = 0; i < f0.points(); ++i) {
    if (f0.instance[i] != 0) continue;
    ++still;
    const Eigen::Vector3d p(f0.lidar[3 * i], f0.lidar[3 * i + 1], f0.lidar[3 * i + 2]);
    const Eigen::Vector3d q = apply(p1.inverse() * p0, p);
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(f0.flow[3 * i + c]) - (q[c] - p[c])));
  }
  ASSERT_GT(still, 1000u) << "no static points to hold to the ego motion";
  EXPECT_LT(worst, 1e-4) << "a point of no instance moved by more than the ego motion";
  const io::FrameData back = train::backward_truth(log, 1);
  size_t on_bodies = 0, labelled = 0;
  for (size_t i = 0; i < back.points(); ++i)
    if (back.instance[i] != 0) ++on_bodies, labelled += back.flow_is_valid[i];
  ASSERT_GT(on_bodies, 50u);
  EXPECT_GT(double(labelled), 0.9 * double(on_bodies));
}
INSTANTIATE_TEST_SUITE_P(TimeReversal, GeneratedLogs, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "Variety" : "Plain"; });

// `flow4d transform --reverse`: the frames in reverse order under ascending timestamps, each labelled with
// its motion towards the next, the original first frame unlabelled; written and read back unchanged.
TEST(TimeReversal, AReversedLogRunsBackwardsWithExactLabels) {
  test::ScratchDir dir("time_reversal_log");
  synth::SceneOptions so = synth::SceneOptions::tiny();
  so.frames = 4;
  so.variety = true;
  std::vector<io::FrameData> scene = synth::make_scene(so);
  synth::add_eval_masks(scene, 1, 35.f);
  synth::write_log(dir / "a.h5", scene, true);
  const train::LogFrames log = train::load_log(dir / "a.h5");
  synth::write_log(dir / "r.h5", train::reversed_log(log), false);
  const io::LogReader reader(dir / "r.h5");  // not load_log: training refuses a frame without labels before the last
  train::LogFrames back;
  for (size_t i = 0; i < reader.frames().size(); ++i) back.frames.push_back(reader.read(i, true));
  ASSERT_EQ(back.frames.size(), 4u);
  for (size_t r = 0; r < 4; ++r) {
    const io::FrameData &f = back.frames[r], &orig = log.frames[3 - r];
    EXPECT_EQ(f.timestamp, log.frames[r].timestamp);
    EXPECT_EQ(f.lidar, orig.lidar) << "frame " << r;
    EXPECT_EQ(f.pose, orig.pose);
    EXPECT_EQ(f.ground_mask, orig.ground_mask);
    if (r == 0 || r == 3) {  // the original last frame has no instance ids; the first has no successor now
      EXPECT_TRUE(f.flow.empty()) << "frame " << r;
      EXPECT_TRUE(f.eval_mask.empty()) << "frame " << r << ": an unlabelled frame asked to be scored";
      continue;
    }
    EXPECT_EQ(f.eval_mask, orig.eval_mask);
    const io::FrameData expected = train::backward_truth(log, 3 - r);
    EXPECT_EQ(f.flow, expected.flow) << "frame " << r;
    EXPECT_EQ(f.flow_is_valid, expected.flow_is_valid);
    EXPECT_EQ(f.flow_category_indices, orig.flow_category_indices);
  }
  // A log with no instance ids cannot be reversed.
  std::vector<io::FrameData> plain = log.frames;
  for (io::FrameData& f : plain) f.instance.clear();
  EXPECT_THROW(train::reversed_log({"plain", plain}), Error);
}

TEST(TimeReversal, RunsRefuseLogsWithoutInstanceIds) {
  test::ScratchDir dir("time_reversal");
  synth::SceneOptions so = synth::SceneOptions::tiny();
  so.frames = 3;
  std::vector<io::FrameData> frames = synth::make_scene(so);
  for (io::FrameData& f : frames) f.instance.clear();
  synth::write_log(dir / "plain.h5", frames, true);
  train::LogFrames log = train::load_log(dir / "plain.h5");
  EXPECT_THROW(train::backward_truth(log, 1), Error);
  train::TrainRun o;
  o.train_logs = {dir / "plain.h5"};
  o.config.voxels.frames = 2;
  o.steps = 2;
  o.out = dir / "w.safetensors";
  o.reverse_time = true;
  try {
    train::run_training(o);
    ADD_FAILURE() << "a run with --reverse-time took a log without instance ids";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("flow_instance_id"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(o.out));
}

// Reversal reaches the steps: a short run with it has no skipped step, differs from the same run without
// it (some samples were read backwards), and resumes bitwise like any run.
TEST(TimeReversal, ARunWithReversalTrainsAndResumesBitwise) {
  test::ScratchDir dir("time_reversal_run");
  synth::SceneOptions so = synth::SceneOptions::tiny();
  so.frames = 4;
  so.seed = 8;
  synth::write_log(dir / "a.h5", synth::make_scene(so), true);
  train::TrainRun o;
  o.train_logs = {dir / "a.h5"};
  o.config.voxels.frames = 2;
  o.steps = 6;
  o.checkpoint_every = 3;
  o.force = true;
  o.mirror = false;
  o.out = dir / "plain.safetensors";
  const train::TrainSummary plain = train::run_training(o);
  o.reverse_time = true;
  o.out = dir / "reversed.safetensors";
  const train::TrainSummary reversed = train::run_training(o);
  ASSERT_EQ(reversed.records.size(), 6u);
  bool differs = false;
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_TRUE(std::isfinite(reversed.records[i].loss)) << "step " << i << " skipped";
    differs = differs || reversed.records[i].loss != plain.records[i].loss;
  }
  EXPECT_TRUE(differs) << "no sample was read backwards";
  o.out = dir / "resumed.safetensors";
  o.steps = 3;
  train::run_training(o);
  o.steps = 6;
  EXPECT_EQ(train::run_training(o).first_step, 3);
  const auto a = io::read_safetensors(dir / "reversed.safetensors").tensors, b = io::read_safetensors(o.out).tensors;
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [key, t] : a) EXPECT_EQ(t.data, b.at(key).data) << key;
}

}  // namespace
}  // namespace flow4d
