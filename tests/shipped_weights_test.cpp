// The weights the demo runs (tools/weights/): they load, they say what trained them, and on held-out
// generated scenes drawn like their training data they beat the pose-flow baseline by the margins measured
// when they were shipped (docs/training.md), through the CPU executor. Measured at shipping, 2 frames:
// EPE_FD 0.226 m against the baseline's 1.423, EPE_BS 0.0030, EPE_FS 0.0120, IoU 0.945, bucketed dynamic
// 0.565 (the weights before them: 0.334, 0.0052, -, 0.935, 0.654); 5 frames: EPE_FD 0.245, EPE_BS 0.0035,
// EPE_FS 0.0058, IoU 0.931, bucketed dynamic 0.559; DeltaFlow, 2 frames: EPE_FD 0.345, EPE_BS 0.0184, EPE_FS
// 0.0219, IoU 0.876, bucketed dynamic 0.664.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>

#include "eval/evaluate_log.h"
#include "flow4d/error.h"
#include "flow4d/synth.h"
#include "flow4d/train.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "tests/scratch_dir.h"
#include "train/sample.h"
#include "train/trainer.h"
#include "train/shipped_weights.h"

namespace flow4d {
namespace {

struct Scores {
  eval::Report model, pose;
};

Scores score_held_out(const io::SafetensorsFile& weights, const std::string& path, const test::ScratchDir& dir) {
  std::vector<train::LogFrames> logs;
  for (uint32_t seed : {1000200u, 1000201u, 1000202u}) {  // not the demo's, not a training seed
    const std::string log_path = dir / ("scene" + std::to_string(seed) + ".h5");
    SynthOptions scene = shipped_scene(seed, 6);
    scene.force = true;
    synthesize_log(log_path, scene);
    logs.push_back(train::load_log(log_path));
  }
  Scores s;
  s.model = train::score_weights(model::config_from_metadata(weights.metadata, path), weights.tensors, logs);
  for (const train::LogFrames& log : logs)
    for (size_t t = 0; t + 1 < log.frames.size(); ++t)
      eval::score_frame(log.frames[t], log.frames[t + 1], eval::pose_flow(log.frames[t], log.frames[t + 1]), s.pose);
  s.pose.finish();
  return s;
}

// Margins per shipped model, a little inside what each scored here when it was shipped.
struct Margins {
  uint32_t frames;
  double fd_share, iou, bs, fs, bucketed;
  std::string model = "flow4d";
};

void expect_beats_the_baseline(const Margins& want) {
  const std::string path =
      train::shipped_weights_path(want.frames, "", want.model);  // a missing file fails here, naming where it looked
  const io::SafetensorsFile weights = io::read_safetensors(path);
  EXPECT_EQ(weights.metadata.count("train.train_logs"), 1u) << "the shipped weights say what they were trained on";
  EXPECT_EQ(model::config_from_metadata(weights.metadata, path).num_frames(), want.frames);
  EXPECT_EQ(model::config_from_metadata(weights.metadata, path).model, want.model);
  test::ScratchDir dir("shipped_weights_" + want.model + std::to_string(want.frames));
  const Scores s = score_held_out(weights, path, dir);
  ASSERT_EQ(s.model.frames, 15u);
  const eval::ThreeWay &m = s.model.frame_mean, &p = s.pose.frame_mean;
  std::printf(
      "shipped %s %u-frame weights, 15 held-out frames: EPE_FD %.4f (pose %.4f), EPE_BS %.4f, EPE_FS %.4f, "
      "IoU %.3f, bucketed dynamic %.3f\n",
      want.model.c_str(), want.frames, m.fd, p.fd, m.bs, m.fs, m.iou, s.model.bucketed_summary.mean_dynamic);
  EXPECT_LT(m.fd, want.fd_share * p.fd) << "dynamic foreground: model " << m.fd << " m, pose baseline " << p.fd << " m";
  EXPECT_GT(m.iou, want.iou);
  EXPECT_LT(m.bs, want.bs);
  EXPECT_LT(m.fs, want.fs);
  EXPECT_LT(m.three_way(), p.three_way());
  EXPECT_LT(s.model.bucketed_summary.mean_dynamic, want.bucketed);
}

TEST(ShippedWeightsTest, BeatThePoseBaselineOnHeldOutScenes) {
  expect_beats_the_baseline({2, 0.3, 0.85, 0.01, 0.05, 0.7});
}

TEST(ShippedWeightsTest, TheFiveFrameWeightsBeatThePoseBaselineToo) {
  expect_beats_the_baseline({5, 0.25, 0.9, 0.006, 0.02, 0.62});
}

TEST(ShippedWeightsTest, TheDeltaFlowWeightsBeatThePoseBaseline) {
  expect_beats_the_baseline({2, 0.3, 0.85, 0.025, 0.03, 0.72, "deltaflow"});
}

TEST(ShippedWeightsTest, OnlyTwoAndFiveFramesAreShipped) {
  EXPECT_THROW(train::shipped_weights(3), Error);
  EXPECT_THROW(train::shipped_weights_path(4), Error);
  EXPECT_STRNE(train::shipped_weights(2).file, train::shipped_weights(5).file);
  EXPECT_STRNE(train::shipped_weights(2).file, train::shipped_weights(2, "deltaflow").file);
  EXPECT_THROW(train::shipped_weights(5, "deltaflow"), Error);
  EXPECT_THROW(train::shipped_weights(2, "pointpillars"), Error);
}

TEST(ShippedWeightsTest, AnOverrideDirectoryWithoutThemIsRefused) {
  test::ScratchDir dir("shipped_weights_env");
  try {
    train::shipped_weights_path(2, dir.path().string());
    ADD_FAILURE() << "an empty FLOW4D_WEIGHTS_DIR was not refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.path().string()), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace flow4d
