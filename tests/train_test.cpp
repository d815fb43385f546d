// `flow4d train` end to end on tiny generated logs (the smoke test of the training issue): the loss falls,
// a run stopped at a checkpoint and resumed ends bit for bit where an uninterrupted one does, the
// augmentation turns the whole scene consistently, and bad requests are refused before any work.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "flow4d/error.h"
#include "flow4d/model.h"
#include "core/half.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "tests/error_of.h"
#include "tests/scratch_dir.h"
#include "tests/train_fixture.h"
#include "train/run_log.h"
#include "eval/evaluate_log.h"
#include "formats/h5log.h"
#include "train/sample.h"
#include "train/trainer.h"

namespace flow4d {
namespace {

using test::recorded_steps;
using test::tiny_log;
using test::tiny_run;

// run_training refuses `o` because its checkpoint belongs to another run, not for some other reason.
bool refused_as_another_run(const train::TrainRun& o) {
  return test::error_of([&] { train::run_training(o); }).find("belongs to a run with other") != std::string::npos;
}

// One sample repeated: 30 Adam steps at lr 1e-3 take the DeFlow loss of an untrained model from about 1.7
// to about 0.6 (measured); the test asks for less than 0.7 of the first step's loss.
TEST(TrainTest, ATinyModelLowersItsLoss) {
  test::ScratchDir dir("train_loss");
  train::TrainRun o = tiny_run(dir, tiny_log(dir, "a.h5", 3, 2), 30);
  o.mirror = false;
  const train::TrainSummary s = train::run_training(o);
  ASSERT_EQ(s.records.size(), 30u);
  double last = 0;
  for (size_t i = 25; i < 30; ++i) last += s.records[i].loss / 5;
  EXPECT_LT(last, 0.7 * s.records[0].loss) << "first " << s.records[0].loss << ", last five " << last;
  EXPECT_GT(s.records[0].points, 100);
  for (const train::StepRecord& r : s.records) {  // the three speed groups' terms are the loss
    EXPECT_NEAR(r.group_mean[0] + r.group_mean[1] + r.group_mean[2], r.loss, 1e-6 * r.loss) << "step " << r.step;
    for (double m : r.group_mean) EXPECT_GE(m, 0.0);
  }
  EXPECT_TRUE(std::filesystem::exists(o.out));
  std::ifstream csv(o.out + ".csv");
  std::string header, first;
  std::getline(csv, header);
  std::getline(csv, first);
  EXPECT_EQ(header, train::RunLog::kHeader);
  EXPECT_EQ(std::count(first.begin(), first.end(), ','), std::count(header.begin(), header.end(), ',')) << first;
}

TEST(TrainTest, AResumedRunMatchesAnUninterruptedOneBitwise) {
  test::ScratchDir dir("train_resume");
  const std::string log = tiny_log(dir, "a.h5", 4, 4);
  train::TrainRun whole = tiny_run(dir, log, 6);
  whole.out = dir / "whole.safetensors";
  train::run_training(whole);

  train::TrainRun part = tiny_run(dir, log, 3);  // stops at the step-3 checkpoint
  part.out = dir / "part.safetensors";
  train::run_training(part);
  part.steps = 6;
  const train::TrainSummary resumed = train::run_training(part);
  EXPECT_EQ(resumed.first_step, 3);
  const auto a = io::read_safetensors(whole.out).tensors, b = io::read_safetensors(part.out).tensors;
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [key, t] : a) {
    ASSERT_TRUE(b.count(key)) << key;
    EXPECT_EQ(t.data, b.at(key).data) << key;  // float == float, element by element: bitwise for non-NaN
  }
  // The last checkpoint exported is the run's output, metadata included; the export replaces nothing unasked.
  const std::string exported = dir / "exported.safetensors";
  train::export_checkpoint(whole.out + ".ckpt", exported, false, false);
  const io::SafetensorsFile e = io::read_safetensors(exported), w = io::read_safetensors(whole.out);
  EXPECT_EQ(e.metadata, w.metadata);
  for (const auto& [key, t] : w.tensors) EXPECT_EQ(t.data, e.tensors.at(key).data) << key;
  EXPECT_THROW(train::export_checkpoint(whole.out + ".ckpt", exported, false, false), Error);
  EXPECT_THROW(train::export_checkpoint(whole.out + ".ckpt", whole.out + ".ckpt", false, true), Error)
      << "the checkpoint itself";
}

// Rotating and mirroring the scene turns the target with it: the residual of each point is A times the
// residual without augmentation (up to float rounding), and every augmented pose stays rigid.
// Batches of two: a step reads the two samples that two steps of batch 1 would, and a resumed run still ends bit for bit where an
// uninterrupted one does (each step's samples follow from the step alone).
TEST(TrainTest, BatchesOfTwoReadTheirSamplesAndResumeBitwise) {
  test::ScratchDir dir("train_batch");
  const std::string log = tiny_log(dir, "a.h5", 8, 4);
  train::TrainRun whole = tiny_run(dir, log, 4);
  whole.batch = 2;
  whole.out = dir / "whole.safetensors";
  const train::TrainSummary s = train::run_training(whole);
  ASSERT_EQ(s.records.size(), 4u);
  for (const auto& r : s.records) EXPECT_TRUE(std::isfinite(r.loss)) << r.step;
  // Step 0 of batch 2 reads samples 0 and 1 of the order: steps 0 and 1 of batch 1.
  train::TrainRun single = tiny_run(dir, log, 2);
  single.out = dir / "single.safetensors";
  const train::TrainSummary one = train::run_training(single);
  EXPECT_EQ(s.records[0].points, one.records[0].points + one.records[1].points);
  train::TrainRun part = tiny_run(dir, log, 3);
  part.batch = 2;
  part.out = dir / "part.safetensors";
  train::run_training(part);
  part.steps = 4;
  train::run_training(part);
  const io::SafetensorsFile a = io::read_safetensors(whole.out), b = io::read_safetensors(part.out);
  for (const auto& [key, t] : a.tensors) ASSERT_EQ(t.data, b.tensors.at(key).data) << key;
  // A checkpoint of batch 2 is not resumed as batch 1.
  part.batch = 1;
  part.steps = 5;
  EXPECT_THROW(train::run_training(part), Error);
}

TEST(TrainTest, AugmentationTurnsTheTargetWithTheScene) {
  test::ScratchDir dir("train_augment");
  const train::LogFrames log = train::load_log(tiny_log(dir, "a.h5", 5, 3));
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  const train::TrainSample plain = train::make_sample(log, 0, cfg, train::Augmentation::none());
  for (const train::Augmentation a : {train::Augmentation{0.7, false}, train::Augmentation{-2.0, true}}) {
    const train::TrainSample turned = train::make_sample(log, 0, cfg, a);  // prepare_input checks rigidity
    ASSERT_EQ(turned.valid, plain.valid);
    const double c = std::cos(a.yaw), s = std::sin(a.yaw), m = a.mirror ? -1 : 1;
    double worst = 0;
    for (Eigen::Index i = 0; i < plain.gt_residual.rows(); ++i) {
      const double x = plain.gt_residual(i, 0), y = plain.gt_residual(i, 1);
      worst = std::max({worst, std::abs(double(turned.gt_residual(i, 0)) - (c * x - s * y)),
                        std::abs(double(turned.gt_residual(i, 1)) - m * (s * x + c * y)),
                        std::abs(double(turned.gt_residual(i, 2)) - double(plain.gt_residual(i, 2)))});
    }
    EXPECT_LT(worst, 1e-4) << "yaw " << a.yaw << (a.mirror ? " mirrored" : "");
  }
}

// A transformed log (`flow4d transform`) is a log like any other: written and read back, its static
// points' ground truth is still the pose flow of its own poses, and mirroring twice gives the log back.
TEST(TrainTest, ATransformedLogKeepsItsGroundTruthConsistent) {
  test::ScratchDir dir("train_transform");
  const io::LogReader log(tiny_log(dir, "a.h5", 5, 3));
  std::vector<io::FrameData> once, twice;
  const train::Augmentation mirror{0.4, true};
  for (size_t i = 0; i < log.frames().size(); ++i) once.push_back(train::augment_frame(log.read(i, true), mirror));
  synth::write_log(dir / "m.h5", once, true);
  const io::LogReader back(dir / "m.h5");
  ASSERT_EQ(back.frames(), log.frames());
  size_t static_points = 0;
  for (size_t i = 0; i + 1 < back.frames().size(); ++i) {
    const io::FrameData f = back.read(i, true), next = back.read(i + 1), original = log.read(i, true);
    ASSERT_EQ(f.points(), original.points());
    EXPECT_EQ(f.ground_mask, original.ground_mask);
    EXPECT_EQ(f.flow_category_indices, original.flow_category_indices);
    const std::vector<float> pose_flow = eval::pose_flow(f, next);
    double worst = 0;
    for (size_t k = 0; k < f.points(); ++k) {
      if (f.flow_category_indices[k] != 0 || !f.flow_is_valid[k]) continue;
      ++static_points;
      for (int a = 0; a < 3; ++a) worst = std::max(worst, std::abs(double(f.flow[3 * k + a]) - pose_flow[3 * k + a]));
    }
    EXPECT_LT(worst, 1e-4) << "frame " << i;
  }
  EXPECT_GT(static_points, 100u);
  // The map of {0.4, mirror} is F R(0.4); its inverse is R(-0.4) F, i.e. the mirror first, then a turn by -0.4:
  // {-0.4} applied to the mirrored-back frames. Mirroring is its own inverse, so {0, mirror} then {-0.4}.
  for (size_t i = 0; i < once.size(); ++i)
    twice.push_back(train::augment_frame(train::augment_frame(once[i], {0, true}), {-0.4, false}));
  for (size_t i = 0; i < once.size(); ++i) {
    const io::FrameData original = log.read(i, true);
    double worst = 0;
    for (size_t v = 0; v < original.lidar.size(); ++v)
      worst = std::max(worst, std::abs(double(twice[i].lidar[v]) - original.lidar[v]));
    for (int v = 0; v < 16; ++v) worst = std::max(worst, std::abs(double(twice[i].pose[v]) - original.pose[v]));
    EXPECT_LT(worst, 1e-4) << "frame " << i;
  }
}

// What a log read back lacks (the real sample has no instance ids) is left out when it is written again,
// and a field of the wrong length is refused before anything is written.
TEST(TrainTest, WriteLogWritesTheFieldsAFrameHas) {
  test::ScratchDir dir("train_write_fields");
  const io::LogReader log(tiny_log(dir, "a.h5", 6, 2));
  std::vector<io::FrameData> frames = {log.read(0, true), log.read(1, true)};
  frames[0].instance.clear();
  frames[1].ground_mask.clear();
  synth::write_log(dir / "b.h5", frames, true);
  const io::LogReader back(dir / "b.h5");
  const io::FrameData f0 = back.read(0, true), f1 = back.read(1, true);
  EXPECT_TRUE(f0.instance.empty());
  EXPECT_EQ(f0.flow, frames[0].flow);
  EXPECT_EQ(f0.ground_mask, frames[0].ground_mask);
  EXPECT_TRUE(f1.ground_mask.empty());
  frames[0].flow_is_valid.pop_back();
  EXPECT_THROW(synth::write_log(dir / "c.h5", frames, true), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "c.h5"));
}

// The mirror alone (--augment mirror) flips which side of the road traffic drives on without turning the
// roads: the same coins as the full augmentation, every yaw 0.
TEST(TrainTest, MirrorOnlyAugmentationKeepsTheCoinsAndDropsTheYaw) {
  std::mt19937_64 full(7), mirror_only(7);
  int mirrored = 0, turned = 0;
  for (int i = 0; i < 200; ++i) {
    const train::Augmentation a = train::Augmentation::draw(full), m = train::Augmentation::draw(mirror_only, false);
    EXPECT_EQ(m.yaw, 0.0);
    EXPECT_EQ(m.mirror, a.mirror) << i;
    mirrored += m.mirror;
    turned += std::abs(a.yaw) > 0.1;
  }
  EXPECT_GT(mirrored, 60);
  EXPECT_LT(mirrored, 140);
  EXPECT_GT(turned, 150);
}

TEST(TrainTest, BadRequestsAreRefusedBeforeAnyWork) {
  test::ScratchDir dir("train_bad");
  const std::string log = tiny_log(dir, "a.h5", 6, 3);
  train::TrainRun o = tiny_run(dir, log, 0);
  EXPECT_THROW(train::run_training(o), Error) << "no steps";
  o = tiny_run(dir, log, 2);
  o.train_logs = {};
  EXPECT_THROW(train::run_training(o), Error) << "no logs";
  o = tiny_run(dir, log, 2);
  o.force = false;
  std::filesystem::copy_file(log, o.out);
  EXPECT_THROW(train::run_training(o), Error) << "an existing --out without --force";
  o = tiny_run(dir, log, 2);
  o.train_logs = {dir / "missing.h5"};
  EXPECT_THROW(train::run_training(o), Error) << "a missing log";
  // A checkpoint of another run (another seed) is not resumed into this one.
  o = tiny_run(dir, log, 1);
  o.out = dir / "other.safetensors";
  train::run_training(o);
  o.seed = 2;
  o.steps = 2;
  EXPECT_THROW(train::run_training(o), Error) << "a checkpoint of another run";
  o.seed = 1;
  o.weighting = train::DeflowWeighting::relative;
  EXPECT_THROW(train::run_training(o), Error) << "a checkpoint trained with the other loss";
  o = tiny_run(dir, log, 2);
  o.log_every = -1;
  EXPECT_NE(test::error_of([&] { train::run_training(o); }).find("--log-every"), std::string::npos);
}

// The steps (0-based) of the CSV's training rows, in file order.
// Without a terminal (a batch job's log file) `flow4d train` writes a line every --log-every steps and at the
// end, each the mean of its steps, and never redraws a bar in place.
TEST(TrainTest, WithoutATerminalTheCommandWritesALineEveryLogEverySteps) {
  test::ScratchDir dir("train_cli_lines");
  const std::string log = tiny_log(dir, "a.h5", 10, 3), err = dir / "stderr.txt", out = dir / "w.safetensors";
  const std::string cmd = std::string(FLOW4D_CLI_PATH) + " train --train " + log +
                          " --frames 2 --steps 5 --log-every 2 --out " + out + " > /dev/null 2> " + err;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(err);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find('\r'), std::string::npos) << text;
  std::vector<std::string> lines;
  std::stringstream s(text);
  for (std::string line; std::getline(s, line);)
    if (line.rfind("step ", 0) == 0) lines.push_back(line);
  ASSERT_EQ(lines.size(), 3u) << text;
  EXPECT_EQ(lines[0].rfind("step 2/5  loss ", 0), 0u) << lines[0];
  EXPECT_EQ(lines[1].rfind("step 4/5  loss ", 0), 0u) << lines[1];
  EXPECT_EQ(lines[2].rfind("step 5/5  loss ", 0), 0u) << lines[2];
  EXPECT_NE(lines[0].find("mean over steps 1-2)"), std::string::npos) << lines[0];
  EXPECT_NE(lines[1].find("mean over steps 3-4)"), std::string::npos) << lines[1];
  EXPECT_NE(lines[2].find("mean over steps 5-5)"), std::string::npos) << lines[2];
}

// The record can be watched between checkpoints, and a run killed after a rewrite that went past its
// checkpoint resumes into a record that holds each step once.
TEST(TrainTest, TheRecordIsRewrittenBetweenCheckpoints) {
  test::ScratchDir dir("train_record");
  const std::string log = tiny_log(dir, "a.h5", 9, 4);
  train::TrainRun o = tiny_run(dir, log, 6);  // checkpoints after steps 3 and 6
  o.log_every = 1;
  struct Killed {};
  std::vector<int64_t> seen_at_step_4;
  EXPECT_THROW(train::run_training(o,
                                   [&](const train::StepRecord& r, int64_t) {
                                     if (r.step < 4) return;
                                     seen_at_step_4 = recorded_steps(o.out + ".csv");
                                     throw Killed{};
                                   }),
               Killed);
  EXPECT_EQ(seen_at_step_4, (std::vector<int64_t>{0, 1, 2, 3}))
      << "rewritten after step 3 (0-based), past the checkpoint";
  EXPECT_TRUE(std::filesystem::exists(o.out + ".png"));
  const train::TrainSummary resumed = train::run_training(o);
  EXPECT_EQ(resumed.first_step, 3);
  EXPECT_EQ(recorded_steps(o.out + ".csv"), (std::vector<int64_t>{0, 1, 2, 3, 4, 5}));
}

// --loss deflow-relative reaches the step: on the same first sample from the same weights, the fast term
// shrinks (its errors are divided by speeds above 1 m/s), the slow and mid terms are the same bits, and the
// weights say which loss made them.
TEST(TrainTest, RelativeLossWeighsOnlyTheFastTerm) {
  test::ScratchDir dir("train_relative");
  const std::string log = tiny_log(dir, "a.h5", 3, 2);
  train::TrainRun metres = tiny_run(dir, log, 1), relative = tiny_run(dir, log, 1);
  metres.out = dir / "metres.safetensors";
  relative.out = dir / "relative.safetensors";
  relative.weighting = train::DeflowWeighting::relative;
  const train::StepRecord a = train::run_training(metres).records.at(0),
                          b = train::run_training(relative).records.at(0);
  EXPECT_EQ(a.group_mean[0], b.group_mean[0]);
  EXPECT_EQ(a.group_mean[1], b.group_mean[1]);
  ASSERT_GT(a.group_mean[2], 0.0) << "the tiny scene has points faster than 1 m/s";
  EXPECT_LT(b.group_mean[2], a.group_mean[2]);
  EXPECT_EQ(io::read_safetensors(relative.out).metadata.at("train.loss"), "deflow-relative");
  EXPECT_EQ(io::read_safetensors(metres.out).metadata.count("train.loss"), 0u);
}

// --block trains another block type from scratch and --half writes float16 weights: both load as a model of
// that type, the half file holds every value as float16 (about half the bytes), and a run started from them
// keeps their block type (another one is refused) whatever its frame count.
TEST(TrainTest, OtherBlockTypesAndHalfWeights) {
  test::ScratchDir dir("train_block");
  const std::string log = tiny_log(dir, "a.h5", 7, 3);
  train::TrainRun o = tiny_run(dir, log, 2);
  o.block = "STDB-D";
  o.out = dir / "full.safetensors";
  train::run_training(o);
  o.half = true;
  o.out = dir / "half.safetensors";
  train::run_training(o);
  for (const std::string& path : {dir / "full.safetensors", dir / "half.safetensors"}) {
    const Model m = Model::load(path);
    EXPECT_EQ(m.info().block, "STDB-D") << path;
    EXPECT_EQ(m.info().frames, 2u);
  }
  const double ratio = double(std::filesystem::file_size(dir / "half.safetensors")) /
                       double(std::filesystem::file_size(dir / "full.safetensors"));
  EXPECT_LT(ratio, 0.55);
  const io::SafetensorsFile full = io::read_safetensors(dir / "full.safetensors");
  const io::SafetensorsFile half = io::read_safetensors(dir / "half.safetensors");
  ASSERT_EQ(full.tensors.size(), half.tensors.size());
  for (const auto& [key, t] : full.tensors)
    for (size_t i = 0; i < t.data.size(); i += 97)
      ASSERT_EQ(half.tensors.at(key).data[i], core::half_to_float(core::half_bits(t.data[i])))
          << key << "[" << i << "]";

  train::TrainRun next = tiny_run(dir, log, 1);
  next.init = dir / "half.safetensors";
  next.out = dir / "next.safetensors";
  train::run_training(next);
  EXPECT_EQ(Model::load(next.out).info().block, "STDB-D");
  next.block = "Conv4D";
  next.out = dir / "other.safetensors";
  EXPECT_THROW(train::run_training(next), Error) << "--init of another block type";
  // No weight's shape involves the frame count, so 2-frame weights seed a 3-frame run.
  next.block.clear();
  next.config.voxels.frames = 3;
  next.out = dir / "three.safetensors";
  train::run_training(next);
  EXPECT_EQ(Model::load(next.out).info().frames, 3u);
  EXPECT_EQ(Model::load(next.out).info().block, "STDB-D");
}

// A run started from weights keeps their grid (voxel size and range), which no weight's shape records:
// weights trained at 0.4 m and continued with the default options come out at 0.4 m, with the range they
// were trained on. A checkpoint is resumed only on its own grid.
TEST(TrainTest, ARunFromWeightsKeepsTheirGrid) {
  test::ScratchDir dir("train_grid");
  const std::string log = tiny_log(dir, "a.h5", 7, 3);
  train::TrainRun o = tiny_run(dir, log, 2);
  o.config.voxels.voxel = 0.4f;
  o.config.voxels.min = {-40.0f, -40.0f, -4.0f};
  o.config.voxels.max = {40.0f, 40.0f, 4.0f};
  o.out = dir / "coarse.safetensors";
  train::run_training(o);

  train::TrainRun next = tiny_run(dir, log, 2);
  next.init = o.out;
  next.out = dir / "next.safetensors";
  train::run_training(next);
  const model::ModelConfig c = model::config_from_metadata(io::read_safetensors(next.out).metadata, next.out);
  EXPECT_EQ(c.voxels.voxel, 0.4f);
  EXPECT_EQ(c.voxels.min, o.config.voxels.min);
  EXPECT_EQ(c.voxels.max, o.config.voxels.max);
  EXPECT_EQ(c.num_frames(), 2u);

  // The first run asked again over another range: its checkpoint, of the old range, is not resumed.
  train::TrainRun other_range = o;
  other_range.config.voxels.min = {-30.0f, -30.0f, -4.0f};
  other_range.config.voxels.max = {30.0f, 30.0f, 4.0f};
  EXPECT_TRUE(refused_as_another_run(other_range));
}

// The frame count is part of the grid a checkpoint must match: no weight's shape depends on it, so a 2-frame
// checkpoint would otherwise resume into a 3-frame run without a word.
TEST(TrainTest, ACheckpointOfAnotherFrameCountIsNotResumed) {
  test::ScratchDir dir("train_frames");
  const std::string log = tiny_log(dir, "a.h5", 8, 4);
  train::TrainRun o = tiny_run(dir, log, 2);
  o.out = dir / "two.safetensors";
  train::run_training(o);
  train::TrainRun three = o;
  three.config.voxels.frames = 3;
  EXPECT_TRUE(refused_as_another_run(three));
  EXPECT_EQ(Model::load(o.out).info().frames, 2u) << "the refused run replaced the first run's weights";
}

// --voxel-size sets the voxel edge over the range, for a fresh run and over --init's grid. A checkpoint of
// another voxel size is not resumed, and a size that gives no usable grid is refused before any work.
TEST(TrainTest, VoxelSizeSetsTheGrid) {
  test::ScratchDir dir("train_voxel");
  const std::string log = tiny_log(dir, "a.h5", 7, 3);
  const auto grid_of = [](const std::string& path) {
    return model::config_from_metadata(io::read_safetensors(path).metadata, path).voxels;
  };
  train::TrainRun o = tiny_run(dir, log, 2);
  o.voxel_size = 0.4;
  o.out = dir / "coarse.safetensors";
  train::run_training(o);
  EXPECT_EQ(grid_of(o.out).voxel, 0.4f);
  EXPECT_EQ(grid_of(o.out).min, model::ModelConfig().voxels.min);
  EXPECT_EQ(grid_of(o.out).max, model::ModelConfig().voxels.max);

  train::TrainRun next = tiny_run(dir, log, 2);
  next.init = o.out;
  next.voxel_size = 0.3;
  next.out = dir / "finer.safetensors";
  train::run_training(next);
  EXPECT_EQ(grid_of(next.out).voxel, 0.3f);
  next.voxel_size = 0.25;  // the same run otherwise: its checkpoint exists
  EXPECT_TRUE(refused_as_another_run(next)) << "a checkpoint of 0.3 m voxels resumed at 0.25 m";
  EXPECT_EQ(grid_of(next.out).voxel, 0.3f);

  for (const double bad : {-0.1, 1e-4, std::nan("")}) {
    train::TrainRun b = tiny_run(dir, log, 2);
    b.voxel_size = bad;
    b.out = dir / "bad.safetensors";
    EXPECT_THROW(train::run_training(b), Error) << bad;
    EXPECT_FALSE(std::filesystem::exists(b.out)) << bad;
    EXPECT_FALSE(std::filesystem::exists(b.out + ".csv")) << bad;
  }
}

}  // namespace
}  // namespace flow4d
