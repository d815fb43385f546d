// The CPU trainer on DeltaFlow (src/train/network.h over src/model/graph_deltaflow.cpp's graph): the
// checkpoint layout it imports and exports (3D conv shapes, the shortcuts' own biases, the VFE's and head's
// prefixes, no tensor for the delta and the broadcast back to the frames), eval mode against the CPU
// executor on the folded graph of its own export, the whole backward against central finite differences in
// double (tests/network_gradient_check.h), and `flow4d train --model deltaflow` end to end.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "cpu/network.h"
#include "flow4d/error.h"
#include "flow4d/model.h"
#include "host_ref/sparse_conv.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "tests/bitwise.h"
#include "tests/error_of.h"
#include "tests/network_gradient_check.h"
#include "tests/scratch_dir.h"
#include "tests/train_fixture.h"
#include "train/network.h"
#include "train/trainer.h"

namespace flow4d {
namespace {

namespace tr = train;
using Index = Eigen::Index;

// The CPU executor folds BatchNorm and the shortcuts' biases into the weights and sums in another order.
constexpr double kEvalTolerance = 1e-4;

// A small DeltaFlow of every kind of step (tests/deltaflow_bruteforce_test.cpp's widths and depths): conv
// shortcuts where the width changes (stage1.1 8 -> 12, stage2.1 12 -> 8, every up's first block, which reads
// [upsampled, skip]) and identity ones (stage1.2, up4.1.1). 64 x 64 x 20 cells: z halves 20 -> 10 -> 5 -> 2
// -> 1, so the level-3 sites at z = 4 have no parent and up2 gives them BatchNorm and ReLU of nothing.
model::ModelConfig small_deltaflow(uint32_t frames) {
  model::ModelConfig c;
  c.model = model::kDeltaFlow;
  c.voxels.frames = frames;
  c.voxels.min = {-6.4f, -6.4f, -2.8f};
  c.voxels.max = {6.4f, 6.4f, 1.2f};
  c.deltaflow.planes = {16, 8, 12, 8, 8, 8, 8, 8, 12, 16};
  c.deltaflow.num_layer = {2, 1, 1, 1, 1, 1, 1, 2, 1};
  return c;
}

// The window of the last `frames` frames of a tiny generated scene; `frames_` owns the points it views.
struct Window {
  std::vector<io::FrameData> frames_;
  model::ModelInput input;
};
Window scene_window(const model::ModelConfig& c, uint32_t seed = 1) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = int(c.num_frames()) + 1;
  o.seed = seed;
  Window w{synth::make_scene(o), {}};
  std::vector<model::LogFrame> window;
  for (size_t i : model::window_indices(c.num_frames() - 1, c.num_frames(), w.frames_.size()))
    window.push_back({w.frames_[i].lidar, w.frames_[i].ground_mask, w.frames_[i].pose});
  w.input = model::prepare_input(window, c);
  return w;
}

core::RowMatrix as_rows(const std::vector<float>& v, Index cols) {
  return Eigen::Map<const core::RowMatrix>(v.data(), Index(v.size()) / cols, cols);
}

using test::bitwise_equal;

size_t step_named(const model::ModelGraph& g, const std::string& name) {
  for (size_t i = 0; i < g.steps.size(); ++i)
    if (g.steps[i].name == name) return i;
  ADD_FAILURE() << "no step " << name;
  return 0;
}

TEST(DeltaFlowTrainParams, ExportOfLoadIsBitwiseTheWeights) {
  const model::ModelConfig small = small_deltaflow(3);
  const core::TensorMap w = model::random_weights(3, small);
  EXPECT_TRUE(bitwise_equal(tr::TrainableFlow4D<float>(small, w).export_weights(), w));
  EXPECT_TRUE(bitwise_equal(tr::TrainableFlow4D<double>(small, w).export_weights(), w));
  model::ModelConfig m18;  // MinkUNet18 as OpenSceneFlow releases it
  m18.model = model::kDeltaFlow;
  const core::TensorMap big = model::random_weights(4, m18);
  EXPECT_TRUE(bitwise_equal(tr::TrainableFlow4D<float>(m18, big).export_weights(), big));
}

TEST(DeltaFlowTrainParams, LayoutsFollowTheGraphBuilder) {
  const model::ModelConfig c = small_deltaflow(3);
  const core::TensorMap w = model::random_weights(5, c);
  tr::TrainableFlow4D<float> net(c, w);
  const model::ModelGraph& g = net.graph();
  // A 3D conv: [out, 3, 3, 3, in] into (27 * in) x out.
  const size_t conv = step_named(g, "backbone.conv_input.0");
  const std::vector<float>& raw = w.at("backbone.conv_input.0.weight").data;
  ASSERT_EQ(w.at("backbone.conv_input.0.weight").shape, (std::vector<int64_t>{8, 3, 3, 3, 16}));
  EXPECT_EQ(net.params().convs[conv].w(13 * 16 + 2, 5), raw[(5 * 27 + 13) * 16 + 2]);
  // A shortcut: the 1x1 quirk ([out,1,1,1,in] read as row-major [in][out]) and its own bias.
  const std::string sc = "backbone.stage1.1.downsample.0";
  const size_t shortcut = step_named(g, sc);
  const tr::ConvLayer<float>& s = net.params().convs[shortcut];
  ASSERT_TRUE(s.has_bias && s.has_bn);
  EXPECT_EQ(s.w(5, 7), w.at(sc + ".weight").data[5 * 12 + 7]);
  EXPECT_EQ(s.bias(3), w.at(sc + ".bias").data[3]);
  EXPECT_EQ(net.parameter(sc + ".bias", 3), s.bias(3));
  EXPECT_FALSE(net.params().convs[step_named(g, "backbone.stage1.1.net.0")].has_bias);
  EXPECT_EQ(net.params().head.w2(30, 1), w.at("flowdecoder.PPmodel_flow.3.weight").data[1 * 32 + 30]);
  EXPECT_EQ(net.params().vfe.w(4, 9), w.at("pc2voxel.feature_net.pfn_layers.0.0.weight").data[9 * 9 + 4]);
  // The delta and the broadcast back keep the model's weights and are no parameter.
  const model::ModelGraph built = model::build_graph(c, w);
  for (const std::string name : {"delta", "to frame voxels"}) {
    const size_t i = step_named(g, name);
    ASSERT_TRUE(net.params().convs[i].fixed) << name;
    ASSERT_EQ(g.steps[i].weights.size(), 1u) << name;
    EXPECT_EQ(g.steps[i].weights[0].w, built.steps[i].weights[0].w) << name;
    EXPECT_EQ(net.params().convs[i].w, built.steps[i].weights[0].w) << name;
  }
  tr::ParamMap<float> p = net.parameters();
  size_t running = 0;
  for (const auto& [key, t] : w) running += key.find(".running_") != std::string::npos;
  EXPECT_EQ(p.size(), w.size() - running);
  EXPECT_EQ(p.count("delta.weight"), 0u);
  p.at(sc + ".bias").data[3] = 42.0f;
  net.set_parameters(p);
  EXPECT_EQ(net.params().convs[shortcut].bias(3), 42.0f);
}

TEST(DeltaFlowTrainForward, EvalModeEqualsCpuExecutor) {
  const model::ModelConfig c = small_deltaflow(3);
  const Window w = scene_window(c);
  tr::TrainableFlow4D<float> net(c, model::random_weights(6, c));
  tr::Flow4DCache<float> cache;
  const tr::Rows<float> r = net.forward(w.input, cache, tr::Mode::Eval);
  const model::ModelOutput want = cpu::run_flow4d_cpu(model::build_graph(c, net.export_weights()), w.input);
  ASSERT_EQ(r.rows(), Index(w.input.pc0_model_points()));
  EXPECT_LE(ref::relative_error(r, as_rows(want.residual, 3)), kEvalTolerance);
  EXPECT_GT(r.cwiseAbs().maxCoeff(), 1e-3f) << "a residual of zeros would pass trivially";
  // Training mode: finite, and not eval mode.
  tr::Flow4DCache<float> train;
  const tr::Rows<float> rt = net.forward(w.input, train, tr::Mode::Train);
  EXPECT_TRUE(rt.allFinite());
  EXPECT_GT(ref::relative_error(rt, r), 1e-2);
}

// Level-3 sites the pooling to level 4 drops (z = 4 of 5): the rows of up2's inverse map with no parent.
size_t parentless_sites(const tr::SampleGeometry& s, const model::ModelGraph& g) {
  const core::KernelMap& m = s.maps[size_t(s.step_map[step_named(g, "backbone.up2.0.net.0")])];
  size_t n = 0;
  for (uint32_t o = 0; o < m.n_out; ++o) {
    bool any = false;
    for (uint32_t k = 0; k < m.K; ++k) any |= m.at(o, k) >= 0;
    n += !any;
  }
  return n;
}

TEST(DeltaFlowTrainBackward, WholeNetworkMatchesFiniteDifferences) {
  const model::ModelConfig c = small_deltaflow(3);
  const Window w = scene_window(c, 2);
  tr::TrainableFlow4D<double> net(c, model::random_weights(11, c));
  const tr::SampleGeometry geometry = tr::prepare_sample(net.graph(), w.input);
  ASSERT_GT(geometry.head_rows.size(), 50u);
  for (uint32_t n : geometry.level_sites) ASSERT_GE(n, 2u) << "every level needs a batch for its BatchNorms";
  const size_t parentless = parentless_sites(geometry, net.graph());
  EXPECT_GT(parentless, 0u) << "the case should have level-3 sites without a parent";
  std::printf("[ small DeltaFlow ] %zu points, level sites", geometry.voxels.point_site.size());
  for (uint32_t n : geometry.level_sites) std::printf(" %u", n);
  std::printf(", %zu parentless at level 3, %zu head points\n", parentless, geometry.head_rows.size());
  const std::string b = "backbone.";
  const std::vector<test::CheckedEntry> entries =
      test::expect_network_gradients(net, geometry, 11,
                                     {"pc2voxel.feature_net.pfn_layers.0.0.weight",  // VFE: reached through the delta
                                      "pc2voxel.feature_net.pfn_layers.0.1.bias",
                                      b + "conv_input.0.weight",
                                      b + "conv_input.4.weight",
                                      b + "stage1.0.net.0.weight",  // strided conv
                                      b + "stage1.0.net.1.weight",  // its BatchNorm
                                      b + "stage3.0.net.1.bias",    // the pooling that drops the z = 4 sites
                                      b + "stage1.1.net.0.weight",
                                      b + "stage1.1.downsample.0.weight",
                                      b + "stage1.1.downsample.0.bias",
                                      b + "stage1.1.downsample.1.weight",  // a shortcut's BatchNorm
                                      b + "stage1.2.net.3.weight",         // an identity shortcut
                                      b + "stage4.1.net.3.weight",         // coarsest level
                                      b + "up1.0.net.0.weight",            // inverse convs
                                      b + "up2.0.net.0.weight",
                                      b + "up2.0.net.1.bias",  // the parentless sites' BatchNorm
                                      b + "up4.0.net.1.weight",
                                      b + "up4.1.0.downsample.0.weight",
                                      b + "up4.1.0.downsample.0.bias",
                                      b + "up4.1.0.net.0.weight",  // reads [upsampled, skip]
                                      b + "up4.1.1.net.3.weight",  // the network's last conv
                                      "flowdecoder.PPmodel_flow.0.weight",
                                      "flowdecoder.PPmodel_flow.1.weight",
                                      "flowdecoder.PPmodel_flow.3.bias"});
  // A bias before a training-mode BatchNorm cancels in its output: autograd's gradient is zero up to
  // rounding, and so is the difference quotient.
  double largest = 0;
  for (const test::CheckedEntry& e : entries) largest = std::max(largest, std::abs(e.numeric));
  for (const test::CheckedEntry& e : entries)
    if (e.key.find("downsample.0.bias") != std::string::npos) {
      EXPECT_LE(std::abs(e.analytic), 1e-9 * largest) << e.key;
      EXPECT_LE(std::abs(e.numeric), 1e-7 * largest) << e.key;
    }
}

using test::tiny_log;
using test::tiny_run;

// A run of the small widths on the default grid (0.2 m over +-51.2 x +-51.2 x +-3.2 m).
train::TrainRun deltaflow_run(const test::ScratchDir& dir, const std::string& log, int64_t steps) {
  train::TrainRun o = tiny_run(dir, log, steps);
  o.model = "deltaflow";
  o.planes = {16, 8, 8, 8, 8, 8, 8, 8, 8, 16};
  o.num_layer = {1, 1, 1, 1, 1, 1, 1, 2, 1};
  return o;
}

// One sample repeated: Adam steps lower the DeFlow loss, and the weights written load as the DeltaFlow they
// are, the folded graph giving the trainer's own eval-mode residual.
TEST(DeltaFlowTrainRun, ATinyModelLowersItsLossAndItsWeightsLoad) {
  test::ScratchDir dir("train_deltaflow");
  train::TrainRun o = deltaflow_run(dir, tiny_log(dir, "a.h5", 3, 2), 30);
  o.mirror = false;
  const train::TrainSummary s = train::run_training(o);
  ASSERT_EQ(s.records.size(), 30u);
  double last = 0;
  for (size_t i = 25; i < 30; ++i) last += s.records[i].loss / 5;
  std::printf("DeltaFlow tiny run: loss %.4f first, %.4f the last five, %.1f s\n", s.records[0].loss, last, s.seconds);
  EXPECT_LT(last, 0.7 * s.records[0].loss) << "first " << s.records[0].loss << ", last five " << last;

  const io::SafetensorsFile f = io::read_safetensors(o.out);
  EXPECT_EQ(f.metadata.at("model"), "deltaflow");
  EXPECT_EQ(f.metadata.at("planes"), "[16,8,8,8,8,8,8,8,8,16]");
  EXPECT_EQ(f.metadata.at("train.model"), "deltaflow");
  EXPECT_EQ(f.metadata.count("train.block"), 0u);
  EXPECT_EQ(Model::load(o.out).info().model, "deltaflow");
  const model::ModelConfig c = model::config_from_metadata(f.metadata, o.out);
  tr::TrainableFlow4D<float> net(c, f.tensors);
  EXPECT_TRUE(bitwise_equal(net.export_weights(), f.tensors));
  const Window w = scene_window(c, 3);
  tr::Flow4DCache<float> cache;
  const tr::Rows<float> r = net.forward(w.input, cache, tr::Mode::Eval);
  const model::ModelOutput want = cpu::run_flow4d_cpu(model::load_graph(o.out), w.input);
  EXPECT_LE(ref::relative_error(r, as_rows(want.residual, 3)), kEvalTolerance);
}

TEST(DeltaFlowTrainRun, AResumedRunMatchesAnUninterruptedOneBitwise) {
  test::ScratchDir dir("train_deltaflow_resume");
  const std::string log = tiny_log(dir, "a.h5", 4, 4);
  train::TrainRun whole = deltaflow_run(dir, log, 6);
  whole.out = dir / "whole.safetensors";
  train::run_training(whole);
  train::TrainRun part = deltaflow_run(dir, log, 3);  // stops at the step-3 checkpoint
  part.out = dir / "part.safetensors";
  train::run_training(part);
  part.steps = 6;
  EXPECT_EQ(train::run_training(part).first_step, 3);
  const auto a = io::read_safetensors(whole.out).tensors, b = io::read_safetensors(part.out).tensors;
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [key, t] : a) EXPECT_EQ(t.data, b.at(key).data) << key;
  // Its checkpoint is not resumed by a Flow4D run, nor by one of other widths.
  train::TrainRun flow4d = tiny_run(dir, log, 7);
  flow4d.out = part.out;
  EXPECT_NE(test::error_of([&] { train::run_training(flow4d); }).find("belongs to a run with other"),
            std::string::npos);
  train::TrainRun wider = part;
  wider.steps = 7;
  wider.planes[1] = 12;
  EXPECT_NE(test::error_of([&] { train::run_training(wider); }).find("belongs to a run with other"), std::string::npos);
}

// The options of one model are refused for the other, and a file's model is not contradicted.
TEST(DeltaFlowTrainRun, OptionsOfTheOtherModelAreRefused) {
  test::ScratchDir dir("train_deltaflow_options");
  const std::string log = tiny_log(dir, "a.h5", 5, 3);
  const auto error = [](train::TrainRun o) { return test::error_of([&] { train::run_training(o); }); };
  train::TrainRun o = deltaflow_run(dir, log, 1);
  o.block = "Conv4D";
  EXPECT_NE(error(o).find("--block Conv4D is a Flow4D block type"), std::string::npos) << error(o);
  o = tiny_run(dir, log, 1);
  o.num_layer = {1, 1, 1, 1, 1, 1, 1, 1, 1};
  EXPECT_NE(error(o).find("DeltaFlow's options"), std::string::npos) << error(o);
  o = deltaflow_run(dir, log, 1);
  o.planes = {16, 8, 16};
  EXPECT_NE(error(o).find("planes must have 10 entries"), std::string::npos) << error(o);
  o.model = "deltaflow3";
  EXPECT_NE(test::error_of([&] { train::plan_run(o); }).find("model must be flow4d or deltaflow"), std::string::npos);

  train::TrainRun first = deltaflow_run(dir, log, 1);
  first.out = dir / "first.safetensors";
  train::run_training(first);
  train::TrainRun next = tiny_run(dir, log, 1);
  next.init = first.out;
  next.out = dir / "next.safetensors";
  next.model = "flow4d";
  EXPECT_NE(error(next).find("is a DeltaFlow model"), std::string::npos) << error(next);
  next.model.clear();
  next.block = "STDB-P";
  EXPECT_NE(error(next).find("--block is a Flow4D option"), std::string::npos) << error(next);
  next.block.clear();
  next.planes = {16, 16, 16, 16, 16, 16, 16, 16, 16, 16};
  EXPECT_NE(error(next).find("--planes asks for"), std::string::npos) << error(next);
  // From the file alone, the run is the file's DeltaFlow, on 3 frames where it was trained on 2.
  next.planes.clear();
  next.config.voxels.frames = 3;
  train::run_training(next);
  const Model m = Model::load(next.out);
  EXPECT_EQ(m.info().model, "deltaflow");
  EXPECT_EQ(m.info().frames, 3u);
}

}  // namespace
}  // namespace flow4d
