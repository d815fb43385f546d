// A training run that diverges stops where it does and writes nothing the weights loader would refuse;
// rates that can only diverge are refused before any work (issue 43, defect 11).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "flow4d/error.h"
#include "flow4d/model.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "tests/error_of.h"
#include "tests/scratch_dir.h"
#include "tests/train_fixture.h"
#include "train/trainer.h"

namespace flow4d {
namespace {

using test::recorded_steps;
using test::tiny_log;
using test::tiny_run;

std::string bytes_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A run that diverges stops at the step where it does, saying so and what to do, before anything the weights
// loader would refuse is written: no --out, and the last checkpoint as it was. At the largest rate accepted
// (1) Adam moves every weight by about 1 a step; a BatchNorm's running variance passes the loader's 1e6 on
// step 3 of this log (measured), where the rate used to end in weights `flow4d weights` refused.
TEST(TrainTest, ADivergedRunStopsAndKeepsItsCheckpoint) {
  test::ScratchDir dir("train_diverged");
  train::TrainRun o = tiny_run(dir, tiny_log(dir, "a.h5", 12, 3), 1);
  o.lr = 1;
  o.checkpoint = dir / "run.ckpt";
  o.out = dir / "one_step.safetensors";
  train::run_training(o);  // one step, and its checkpoint
  const std::string kept = bytes_of(o.checkpoint);
  o.steps = 12;  // the same run, resumed
  o.out = dir / "w.safetensors";
  const std::string e = test::error_of([&] { train::run_training(o); });
  EXPECT_NE(e.find("diverged at step "), std::string::npos) << e;
  EXPECT_EQ(e.find("diverged at step 1/"), std::string::npos) << "step 1 is the checkpoint's: " << e;
  EXPECT_NE(e.find("Lower --lr (1 here; the default is 0.001)"), std::string::npos) << e;
  EXPECT_NE(e.find("'" + o.checkpoint + "' of step 1 is kept"), std::string::npos) << e;
  EXPECT_FALSE(std::filesystem::exists(o.out));
  EXPECT_EQ(bytes_of(o.checkpoint), kept) << "the last good checkpoint, not the diverged state";
  EXPECT_GE(recorded_steps(o.out + ".csv").size(), 2u) << "the record reaches the diverged step";
  train::export_checkpoint(o.checkpoint, dir / "kept.safetensors", false, false);
  EXPECT_NO_THROW(Model::load(dir / "kept.safetensors"));
}

// A rate that can only diverge is refused by name before any work, as are a NaN rate floor or clipping norm.
TEST(TrainTest, UnusableRatesAreRefusedByName) {
  test::ScratchDir dir("train_rates");
  const std::string log = tiny_log(dir, "a.h5", 6, 3);
  for (const double lr : {std::nan(""), -1e-3, 0.0, HUGE_VAL, 1e300, 2.0}) {
    train::TrainRun o = tiny_run(dir, log, 1);
    o.lr = lr;
    EXPECT_NE(test::error_of([&] { train::run_training(o); }).find("--lr "), std::string::npos) << lr;
    EXPECT_FALSE(std::filesystem::exists(o.out)) << lr;
  }
  train::TrainRun o = tiny_run(dir, log, 1);
  o.lr_min = std::nan("");
  EXPECT_NE(test::error_of([&] { train::run_training(o); }).find("--lr-min"), std::string::npos);
  o = tiny_run(dir, log, 1);
  for (const double clip : {std::nan(""), HUGE_VAL, -1.0}) {
    o.clip = clip;
    EXPECT_NE(test::error_of([&] { train::run_training(o); }).find("--clip"), std::string::npos) << clip;
  }
  const std::string cmd = std::string(FLOW4D_CLI_PATH) + " train --train " + log + " --steps 1 --lr 1e300 --out " +
                          (dir / "cli.safetensors") + " > /dev/null 2> " + (dir / "err.txt");
  EXPECT_NE(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_NE(bytes_of(dir / "err.txt").find("--lr 1e+300 is not a usable learning rate"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "cli.safetensors"));
}

// --half is checked as the file will hold it: a BatchNorm mean of 1e5 passes the float32 check but is
// infinite in float16 (largest 65504), which the loader refuses; neither the run nor an export writes it.
TEST(TrainTest, HalfWeightsTheLoaderWouldRefuseAreNotWritten) {
  test::ScratchDir dir("train_half_range");
  core::TensorMap w = model::random_flow4d_weights(1);
  const auto mean =
      std::find_if(w.begin(), w.end(), [](const auto& t) { return t.first.find("running_mean") != std::string::npos; });
  ASSERT_NE(mean, w.end());
  std::fill(mean->second.data.begin(), mean->second.data.end(), 1e5f);
  model::ModelConfig config;
  config.voxels.frames = 2;
  train::TrainRun o = tiny_run(dir, tiny_log(dir, "a.h5", 6, 3), 1);
  o.init = dir / "init.safetensors";
  io::write_safetensors(o.init, w, model::metadata_for(config, "test"), true);
  o.half = true;
  const std::string e = test::error_of([&] { train::run_training(o); });
  EXPECT_NE(e.find("float16"), std::string::npos) << e;
  EXPECT_NE(e.find(mean->first), std::string::npos) << e;
  EXPECT_FALSE(std::filesystem::exists(o.out));
  EXPECT_THROW(train::export_checkpoint(o.out + ".ckpt", dir / "half.safetensors", true, false), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "half.safetensors"));
  train::export_checkpoint(o.out + ".ckpt", dir / "full.safetensors", false, false);
  EXPECT_NO_THROW(Model::load(dir / "full.safetensors"));
}

}  // namespace
}  // namespace flow4d
