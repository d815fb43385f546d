// DeltaFlow as the engine builds it (src/model/graph_deltaflow.cpp, docs/model.md §8): the checkpoint layout
// of OpenSceneFlow's variants, the options the engine refuses, the delta step against its definition
// (host_ref/time_delta.h), and the Vulkan executor against the CPU one on a generated log and the AV2 sample.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>

#include "cpu/network.h"
#include "flow4d/error.h"
#include "formats/h5log.h"
#include "host_ref/time_delta.h"
#include "model/layer_check.h"
#include "model/vulkan_network.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "tests/error_of.h"
#include "io/safetensors.h"
#include "tests/cli_run.h"
#include "tests/gpu_test.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

namespace fs = std::filesystem;

model::ModelConfig deltaflow_config(std::vector<uint32_t> num_layer = {2, 2, 2, 2, 2, 2, 2, 2, 2}) {
  model::ModelConfig c;
  c.model = model::kDeltaFlow;
  c.deltaflow.num_layer = std::move(num_layer);
  return c;
}

struct LayoutCount {
  size_t entries = 0;    // state_dict entries, num_batches_tracked included
  uint64_t learned = 0;  // weights, biases, BatchNorm gamma and beta
};

LayoutCount count_layout(const model::ModelConfig& c) {
  LayoutCount n;
  for (const auto& [key, shape] : model::model_tensor_shapes(c)) {
    ++n.entries;
    if (key.size() > 13 && key.compare(key.size() - 13, 13, ".running_mean") == 0) ++n.entries;  // its counter
    if (key.find(".running_") != std::string::npos) continue;
    uint64_t v = 1;
    for (int64_t d : shape) v *= uint64_t(d);
    n.learned += v;
  }
  return n;
}

// Counts from OpenSceneFlow's module definitions (its src/models/basic/sparse_encoder.py at 848bf86).
TEST(DeltaFlowLayoutTest, TheVariantsHaveOpenSceneFlowsTensors) {
  const LayoutCount m18 = count_layout(deltaflow_config());
  EXPECT_EQ(m18.entries, 316u);
  EXPECT_EQ(m18.learned, 19938339u);
  const LayoutCount small = count_layout(deltaflow_config({1, 1, 1, 1, 1, 1, 1, 1, 1}));
  EXPECT_EQ(small.entries, 220u);
  EXPECT_EQ(small.learned, 10575715u);
  const LayoutCount m34 = count_layout(deltaflow_config({2, 3, 4, 6, 2, 2, 2, 2, 2}));
  EXPECT_EQ(m34.entries, 400u);
  EXPECT_EQ(m34.learned, 42063395u);

  const auto shapes = model::model_tensor_shapes(deltaflow_config());
  EXPECT_EQ(shapes.at("backbone.conv_input.0.weight"), (std::vector<int64_t>{32, 3, 3, 3, 16}));
  EXPECT_EQ(shapes.at("backbone.stage1.0.net.0.weight"), (std::vector<int64_t>{32, 2, 2, 2, 32}));
  EXPECT_EQ(shapes.at("backbone.stage1.1.downsample.0.weight"), (std::vector<int64_t>{64, 1, 1, 1, 32}));
  EXPECT_EQ(shapes.at("backbone.stage1.1.downsample.0.bias"), (std::vector<int64_t>{64}));
  EXPECT_EQ(shapes.at("backbone.up1.0.net.0.weight"), (std::vector<int64_t>{128, 2, 2, 2, 256}));
  EXPECT_EQ(shapes.at("backbone.up1.1.0.net.0.weight"), (std::vector<int64_t>{128, 3, 3, 3, 384}));
  EXPECT_EQ(shapes.at("backbone.up4.1.0.downsample.0.weight"), (std::vector<int64_t>{16, 1, 1, 1, 48}));
  EXPECT_EQ(shapes.at("pc2voxel.feature_net.pfn_layers.0.0.weight"), (std::vector<int64_t>{16, 9}));
  EXPECT_EQ(shapes.at("flowdecoder.PPmodel_flow.0.weight"), (std::vector<int64_t>{32, 32}));
  EXPECT_FALSE(shapes.count("backbone.stage4.1.downsample.0.weight")) << "256 -> 256 needs no shortcut conv";
}

TEST(DeltaFlowLayoutTest, OptionsTheEngineDoesNotImplementAreRefusedByName) {
  const auto refused = [](model::ModelConfig c) { return test::error_of([&] { model::model_tensor_shapes(c); }); };
  model::ModelConfig c = deltaflow_config();
  c.deltaflow.decoder = "deflow";
  EXPECT_NE(refused(c).find("decoder_option 'deflow' is not implemented"), std::string::npos) << refused(c);
  c = deltaflow_config();
  c.deltaflow.planes = {16, 32, 64};
  EXPECT_NE(refused(c).find("planes must have 10 entries"), std::string::npos) << refused(c);
  c = deltaflow_config();
  c.deltaflow.planes[0] = 32;
  EXPECT_NE(refused(c).find("start and end with 16"), std::string::npos) << refused(c);
  c = deltaflow_config({2, 2, 0, 2, 2, 2, 2, 2, 2});
  EXPECT_NE(refused(c).find("num_layer[2] = 0"), std::string::npos) << refused(c);
  c = deltaflow_config();
  c.model = "sceneflow9000";
  EXPECT_NE(refused(c).find("model 'sceneflow9000' is not known"), std::string::npos) << refused(c);
  // A Flow4D tensor in a DeltaFlow file is named.
  core::TensorMap w = model::random_weights(1, deltaflow_config());
  w["embedder_4D.feature_net.pfn_layers.0.0.weight"] = {{16, 9}, std::vector<float>(144, 0.0f)};
  const std::string e = test::error_of([&] { model::build_graph(deltaflow_config(), w); });
  EXPECT_NE(e.find("unexpected tensor 'embedder_4D"), std::string::npos) << e;
  EXPECT_NE(e.find("DeltaFlow"), std::string::npos) << e;
}

// The metadata names the model and its options; what is written is read back.
TEST(DeltaFlowLayoutTest, MetadataRoundTrips) {
  model::ModelConfig c = deltaflow_config({1, 1, 1, 1, 1, 1, 1, 1, 1});
  c.deltaflow.decay_factor = 0.25;
  c.voxels.voxel = 0.15f;
  const auto m = model::metadata_for(c, "test");
  EXPECT_EQ(m.at("model"), "deltaflow");
  EXPECT_EQ(m.at("num_layer"), "[1,1,1,1,1,1,1,1,1]");
  const model::ModelConfig back = model::config_from_metadata(m, "x.safetensors");
  EXPECT_TRUE(back.is_deltaflow());
  EXPECT_EQ(back.deltaflow.num_layer, c.deltaflow.num_layer);
  EXPECT_EQ(back.deltaflow.planes, c.deltaflow.planes);
  EXPECT_EQ(back.deltaflow.decay_factor, 0.25);
  EXPECT_EQ(back.voxels.voxel, 0.15f);
  auto bad = m;
  bad.erase("planes");
  EXPECT_NE(test::error_of([&] { model::config_from_metadata(bad, "x.safetensors"); }).find("without 'planes'"),
            std::string::npos);
  bad = m;
  bad["num_layer"] = "[1, -1]";
  EXPECT_NE(test::error_of([&] { model::config_from_metadata(bad, "x.safetensors"); }).find("whole numbers"),
            std::string::npos);
}

// A tiny generated log and the model's window for its last target; `frames` owns what `input` views.
struct GeneratedWindow {
  std::vector<io::FrameData> frames;
  model::ModelInput input;
};
GeneratedWindow generated_window(const model::ModelConfig& c, uint32_t seed) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = c.num_frames() + 1;
  o.seed = seed;
  GeneratedWindow w{synth::make_scene(o), {}};
  std::vector<model::LogFrame> window;
  for (size_t i : model::window_indices(c.num_frames() - 1, c.num_frames(), w.frames.size()))
    window.push_back({w.frames[i].lidar, w.frames[i].ground_mask, w.frames[i].pose});
  w.input = model::prepare_input(window, c);
  return w;
}

// The graph's delta step (a pooling over the frames with the model's own weights) is the definition,
// within a few float32 roundings: the definition subtracts first, the pooling weighs each frame.
TEST(DeltaFlowTest, TheDeltaStepIsTheDefinition) {
  model::ModelConfig c = deltaflow_config({1, 1, 1, 1, 1, 1, 1, 1, 1});
  const model::ModelGraph g = model::untrained_graph(c, 3);
  const GeneratedWindow w = generated_window(c, 2);
  const model::ModelInput& in = w.input;
  const model::ModelOutput out = cpu::run_flow4d_cpu(g, in, true);
  const core::RowMatrix& frames = out.layers.at("frame voxel features");
  const core::RowMatrix& delta = out.layers.at("delta");
  const ref::Voxelization v = ref::voxelize(
      [&] {
        std::vector<core::FramePoints> f;
        for (uint32_t t = 0; t < in.points.size(); ++t) f.push_back({in.points[t], in.to_reference[t], t});
        return f;
      }(),
      c.voxels);
  ASSERT_EQ(size_t(frames.rows()), v.sites.size());
  const ref::TimeDelta want = ref::time_delta(v.sites, frames, ref::delta_coefficients(5, 0.4));
  ASSERT_EQ(delta.rows(), want.features.rows());
  ASSERT_GT(want.features.rows(), 1000) << "the test wants a real union";
  EXPECT_LT(want.features.rows(), frames.rows()) << "frames share sites";
  const double scale = want.features.cwiseAbs().maxCoeff();
  EXPECT_LE((delta - want.features).cwiseAbs().maxCoeff(), 1e-6 * scale);
  EXPECT_EQ(out.layers.at("voxel features").rows(), frames.rows()) << "the output is back on the frames' sites";
}

class DeltaFlowGpuTest : public test::GpuTest {
 protected:
  // Both executors, every layer within 1e-4 relative; returns the largest residual flow difference (m).
  double compare(const model::ModelGraph& g, const model::ModelInput& in) {
    model::VulkanNetwork gpu(ctx(), g);
    const model::ModelOutput a = gpu.run(in, true), b = cpu::run_flow4d_cpu(g, in, true);
    for (const auto& l : model::compare_layers(g, a, b)) EXPECT_LE(l.max_rel, 1e-4) << l.name;
    const model::ModelOutput lean = gpu.run(in);
    EXPECT_EQ(lean.residual, a.residual) << "the Vulkan memory plan changed the result";
    EXPECT_EQ(a.pc0_site, b.pc0_site);
    return model::max_abs_diff(a.residual, b.residual);
  }
};

TEST_F(DeltaFlowGpuTest, GeneratedFiveFrameWindowMatchesTheCpu) {
  const model::ModelConfig c = deltaflow_config();
  const model::ModelGraph g = model::untrained_graph(c, 4);
  const double diff = compare(g, generated_window(c, 5).input);
  EXPECT_LE(diff, 1e-4);
  std::printf("DeltaFlow MinkUNet18, generated window: max |residual difference| Vulkan vs CPU %.3g m\n", diff);
}

// OpenSceneFlow's published geometry: 0.15 m voxels over +-38.4 x +-38.4 x +-3 m, 512 x 512 x 40, whose z
// halves to 5 and then 2 (the level-3 sites at z = 4 have no parent).
TEST_F(DeltaFlowGpuTest, Av2SampleInThePublishedGeometryMatchesTheCpu) {
  const std::string av2 = std::string(FLOW4D_SHARED_DIR) + "/data/av2_sample/7fab2350-7eaf-3b7e-a39d-6937a4c1bede.h5";
  if (!fs::exists(av2)) GTEST_SKIP() << "optional data absent: " << av2;
  io::LogReader log(av2);
  const std::vector<io::FrameData> f = {log.read(0), log.read(1)};
  model::ModelConfig c = deltaflow_config({1, 1, 1, 1, 1, 1, 1, 1, 1});
  c.voxels.frames = 2;
  c.voxels.voxel = 0.15f;
  c.voxels.min = {-38.4f, -38.4f, -3.0f};
  c.voxels.max = {38.4f, 38.4f, 3.0f};
  ASSERT_EQ(c.voxels.grid().z, 40u);
  const model::ModelGraph g = model::untrained_graph(c, 8);
  const std::vector<model::LogFrame> window = {{f[0].lidar, f[0].ground_mask, f[0].pose},
                                               {f[1].lidar, f[1].ground_mask, f[1].pose}};
  const model::ModelInput in = model::prepare_input(window, c);
  const double diff = compare(g, in);
  EXPECT_LE(diff, 1e-4);
  std::printf("DeltaFlow on the AV2 sample (0.15 m, z 40): max |residual difference| Vulkan vs CPU %.3g m\n", diff);
}

using CommandResult = test::CliRun;
CommandResult flow4d_command(const std::string& args) { return test::run_cli(args); }

// A DeltaFlow weights file through the commands a user runs: weights, infer with --check on Vulkan, the CPU
// backend, eval of what infer wrote, and a training step from it, whose weights are DeltaFlow's again.
TEST_F(DeltaFlowGpuTest, TheCommandsRunADeltaFlowWeightsFile) {
  test::ScratchDir dir("deltaflow_cli");
  model::ModelConfig c = deltaflow_config({1, 1, 1, 1, 1, 1, 1, 1, 1});
  c.deltaflow.planes = {16, 16, 16, 16, 16, 16, 16, 16, 16, 16};
  c.voxels.frames = 2;
  const std::string weights = dir / "deltaflow.safetensors", log = dir / "scene.h5";
  io::write_safetensors(weights, model::random_weights(3, c), model::metadata_for(c, "test"));
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 3;
  o.azimuth_steps = 120;
  synth::write_log(log, synth::make_scene(o), true);

  const CommandResult info = flow4d_command("weights " + weights);
  ASSERT_EQ(info.status, 0) << info.out;
  EXPECT_NE(info.out.find("DeltaFlow model (num_layer [1,1,1,1,1,1,1,1,1], decay 0.4, default head), 2 frames"),
            std::string::npos)
      << info.out;
  const CommandResult run =
      flow4d_command("infer --weights " + weights + " --input " + log + " --check --output " + (dir / "flow.h5"));
  ASSERT_EQ(run.status, 0) << run.out;
  EXPECT_NE(run.out.find("check: PASS"), std::string::npos) << run.out;
  const CommandResult cpu = flow4d_command("infer --backend cpu --weights " + weights + " --input " + log +
                                           " --output " + (dir / "flow_cpu.h5"));
  ASSERT_EQ(cpu.status, 0) << cpu.out;
  const CommandResult scored = flow4d_command("eval --pred " + (dir / "flow.h5") + " --gt " + log);
  ASSERT_EQ(scored.status, 0) << scored.out;
  EXPECT_NE(scored.out.find("EPE"), std::string::npos) << scored.out;
  const CommandResult train = flow4d_command("train --init " + weights + " --train " + log +
                                             " --frames 2 --steps 1 --out " + (dir / "trained.safetensors"));
  ASSERT_EQ(train.status, 0) << train.out;
  const CommandResult trained = flow4d_command("weights " + (dir / "trained.safetensors"));
  ASSERT_EQ(trained.status, 0) << trained.out;
  EXPECT_NE(trained.out.find("DeltaFlow model (num_layer [1,1,1,1,1,1,1,1,1], decay 0.4, default head), 2 frames"),
            std::string::npos)
      << trained.out;
}

// The README's demo with the shipped DeltaFlow weights: it runs them (and says so) and scores them against
// the pose baseline; DeltaFlow ships for 2 frames only, and asking for 5 is refused by name.
TEST_F(DeltaFlowGpuTest, TheDemoRunsTheShippedDeltaFlowWeights) {
  test::ScratchDir dir("deltaflow_demo");
  const CommandResult demo = flow4d_command("demo --model deltaflow --out-dir " + dir.path().string());
  ASSERT_EQ(demo.status, 0) << demo.out;
  EXPECT_NE(demo.out.find("deltaflow-2f-synth.safetensors"), std::string::npos) << demo.out;
  EXPECT_NE(demo.out.find("the pose-flow baseline"), std::string::npos) << demo.out;
  const CommandResult five = flow4d_command("demo --model deltaflow --frames 5 --out-dir " + (dir / "five"));
  EXPECT_NE(five.status, 0);
  EXPECT_NE(five.out.find("shipped DeltaFlow weights for 2 frames"), std::string::npos) << five.out;
}

}  // namespace
}  // namespace flow4d
