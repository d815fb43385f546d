// The Flow4D model: checkpoint layout and loading, Vulkan against the CPU executor on the real AV2 sample
// (2 frames) and on a generated 5-frame log, and bad input through the library and the flow4d command.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "flow4d/error.h"
#include "formats/h5log.h"
#include "formats/png.h"
#include "io/safetensors.h"
#include "cpu/network.h"
#include "model/layer_check.h"
#include "model/profile.h"
#include "model/vulkan_network.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "tests/bitwise.h"
#include "tests/cli_run.h"
#include "tests/gpu_test.h"
#include "tests/tiny_model.h"
#include "vk/kernel.h"

namespace flow4d {
namespace {

namespace fs = std::filesystem;

const std::string kAv2 = std::string(FLOW4D_SHARED_DIR) + "/data/av2_sample/7fab2350-7eaf-3b7e-a39d-6937a4c1bede.h5";

fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("flow4d_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(ModelLayoutTest, OfficialShapesAreTheReleasedCheckpoint) {
  const auto shapes = model::flow4d_tensor_shapes();
  EXPECT_EQ(shapes.size(), 527u - 86u);  // 86 num_batches_tracked counters are not weights
  uint64_t learnable = 0;
  for (const auto& [k, s] : shapes) {
    if (k.find("running_") != std::string::npos) continue;
    uint64_t n = 1;
    for (auto d : s) n *= uint64_t(d);
    learnable += n;
  }
  EXPECT_EQ(learnable, 4603059u);
  EXPECT_EQ(shapes.at("network_4D.STDB_1_2_1.fusion_conv_1.weight"), (std::vector<int64_t>{32, 1, 1, 1, 1, 128}));
  EXPECT_EQ(shapes.at("network_4D.up_subm_5.weight"), (std::vector<int64_t>{64, 2, 2, 1, 1, 64}));
}

// BN folded into the weights; the 1x1x1x1 weight read as [in][out]; concat inputs split in order.
TEST(ModelLayoutTest, FoldingAndTheOneByOneQuirk) {
  model::ModelConfig cfg;
  core::TensorMap w = model::random_flow4d_weights(3);
  const std::string p = "network_4D.STDB_1_1_1.";
  // Identity BatchNorm for fusion_conv_1, so the folded weight is the stored one.
  for (const char* leaf : {"weight", "bias", "running_mean", "running_var"})
    for (auto& v : w[p + "bn_fusion_1." + leaf].data)
      v = leaf == std::string("weight") ? 1.0f : leaf == std::string("running_var") ? 1.0f - 1e-5f : 0.0f;
  auto& fused = w[p + "fusion_conv_1.weight"];  // stored [16, 1, 1, 1, 1, 48]
  for (size_t i = 0; i < fused.data.size(); ++i) fused.data[i] = float(i);
  const model::ModelGraph g = model::build_flow4d_graph(cfg, w);
  const model::ConvStep* f1 = nullptr;
  for (const auto& s : g.steps)
    if (s.name == p + "fusion_conv_1") f1 = &s;
  ASSERT_NE(f1, nullptr);
  ASSERT_EQ(f1->weights.size(), 3u);  // S1 (16), T1 (16), x (16)
  for (uint32_t part = 0; part < 3; ++part)
    for (uint32_t ci = 0; ci < 16; ++ci)
      for (uint32_t co = 0; co < 16; ++co)
        ASSERT_FLOAT_EQ(f1->weights[part].w(ci, co), float((part * 16 + ci) * 16 + co))
            << "flat buffer read as [in][out]";
  // A spatial conv: W[k][ci][co] = stored[co][k][ci] * gamma / sqrt(var + eps); bias = beta - mean * scale.
  const model::ConvStep& s1 = g.steps[0];
  ASSERT_EQ(s1.name, p + "spatial_conv_1");
  const auto& raw = w[p + "spatial_conv_1.weight"].data;
  const auto& bn = p + "bn_s_1.";
  for (uint32_t co : {0u, 7u, 15u}) {
    const double scale = w[bn + "weight"].data[co] / std::sqrt(double(w[bn + "running_var"].data[co]) + 1e-5);
    EXPECT_NEAR(s1.weights[0].w(13 * 16 + 5, co), raw[(co * 27 + 13) * 16 + 5] * scale, 1e-6);
    EXPECT_NEAR(s1.bias[co], w[bn + "bias"].data[co] - w[bn + "running_mean"].data[co] * scale, 1e-6);
  }
  EXPECT_EQ(s1.act, core::Activation::LeakyReLU);
}

std::string build_error(const core::TensorMap& w, const model::ModelConfig& cfg = {}) {
  try {
    model::build_flow4d_graph(cfg, w);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ModelLayoutTest, BadWeightsAreNamed) {
  core::TensorMap w = model::random_flow4d_weights(4);
  auto missing = w;
  missing.erase("network_4D.STDB_3_2_1.temporal_conv_2.weight");
  EXPECT_NE(build_error(missing).find("missing tensor 'network_4D.STDB_3_2_1.temporal_conv_2.weight'"),
            std::string::npos);
  auto shaped = w;
  shaped["network_4D.up_subm_3.weight"].shape = {64, 2, 2, 2, 1, 32};
  EXPECT_NE(build_error(shaped).find("'network_4D.up_subm_3.weight' has shape [64, 2, 2, 2, 1, 32]"),
            std::string::npos);
  auto extra = w;
  extra["network_4D.STDB_6_1_1.spatial_conv_1.weight"] = {{1}, {0.0f}};
  EXPECT_NE(build_error(extra).find("unexpected tensor 'network_4D.STDB_6_1_1"), std::string::npos);
  model::ModelConfig frames11;
  frames11.voxels.frames = 11;
  EXPECT_NE(build_error(w, frames11).find("num_frames must be 2 to 10"), std::string::npos);
}

TEST(ModelLayoutTest, SafetensorsRoundTripAndCorruptFiles) {
  const fs::path dir = temp_dir();
  const std::string path = (dir / "w.safetensors").string();
  model::ModelConfig cfg;
  cfg.voxels.frames = 3;
  const core::TensorMap w = model::random_flow4d_weights(5);
  io::write_safetensors(path, w, model::metadata_for(cfg, "test"), true);
  EXPECT_THROW(io::write_safetensors(path, w, {}, false), Error) << "existing files are kept";
  const model::ModelGraph g = model::load_graph(path);
  EXPECT_EQ(g.config.num_frames(), 3u);
  EXPECT_EQ(g.config.voxels.grid(), (core::Grid{512, 512, 32, 3}));

  const auto size = fs::file_size(path);
  auto expect_error = [&](const std::string& file, const std::string& needle) {
    try {
      model::load_graph(file);
      ADD_FAILURE() << "loaded " << file;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const std::string cut = (dir / "cut.safetensors").string();
  fs::copy_file(path, cut, fs::copy_options::overwrite_existing);
  fs::resize_file(cut, size - 1000);
  expect_error(cut, "truncated");
  fs::resize_file(cut, 5);
  expect_error(cut, "shorter than its 8-byte header");
  {
    std::ofstream junk(cut, std::ios::binary | std::ios::trunc);
    const uint64_t n = 6;
    junk.write(reinterpret_cast<const char*>(&n), 8);
    junk << "{oops}";
  }
  expect_error(cut, "header is not JSON");
  io::write_safetensors(cut, w, {{"format", "flow4d-vk/1"}}, true);
  expect_error(cut, "no 'num_frames'");
  expect_error((dir / "absent.safetensors").string(), "cannot open");
  fs::remove_all(dir);
}

TEST(ModelPipelineTest, WindowsClampHistoryAtTheStart) {
  EXPECT_EQ(model::window_indices(0, 5, 10), (std::vector<size_t>{0, 0, 0, 0, 1}));
  EXPECT_EQ(model::window_indices(2, 5, 10), (std::vector<size_t>{0, 0, 1, 2, 3}));
  EXPECT_EQ(model::window_indices(6, 5, 10), (std::vector<size_t>{3, 4, 5, 6, 7}));
  EXPECT_EQ(model::window_indices(0, 2, 2), (std::vector<size_t>{0, 1}));
  EXPECT_THROW(model::window_indices(9, 5, 10), Error) << "the last frame has no successor";
}

class ModelGpuTest : public test::GpuTest {
 protected:
  // Both executors on one window; returns the largest final flow difference.
  double compare(const model::ModelGraph& g, const std::vector<io::FrameData>& window,
                 model::ModelOutput* gpu_out = nullptr) {
    std::vector<model::LogFrame> frames;
    for (const auto& f : window) frames.push_back({f.lidar, f.ground_mask, f.pose});
    const model::ModelInput in = model::prepare_input(frames, g.config);
    model::VulkanNetwork gpu(ctx(), g);
    const model::ModelOutput a = gpu.run(in, true), b = cpu::run_flow4d_cpu(g, in, true);
    for (const auto& l : model::compare_layers(g, a, b)) EXPECT_LE(l.max_rel, 1e-4) << l.name;
    // Without the layers kept, both executors reuse slot memory; the flow must not change by a bit.
    const model::ModelOutput lean_gpu = gpu.run(in), lean_cpu = cpu::run_flow4d_cpu(g, in);
    EXPECT_EQ(lean_gpu.residual, a.residual) << "the Vulkan memory plan changed the result";
    EXPECT_EQ(lean_cpu.residual, b.residual) << "freeing dead slots on the CPU changed the result";
    EXPECT_EQ(a.pc0_site, b.pc0_site);
    EXPECT_GT(a.sites, 0u);
    const auto& pc0 = window[window.size() - 2];
    const model::SceneFlow fa = model::compose_flow(pc0.lidar, in, a), fb = model::compose_flow(pc0.lidar, in, b);
    EXPECT_EQ(fa.is_dynamic.size(), pc0.points());
    if (gpu_out) *gpu_out = a;
    return model::max_abs_diff(fa.flow, fb.flow);
  }
};

TEST_F(ModelGpuTest, Av2SampleTwoFrameModelMatchesTheCpu) {
  if (!fs::exists(kAv2)) GTEST_SKIP() << "optional data absent: " << kAv2;
  io::LogReader log(kAv2);
  ASSERT_EQ(log.frames().size(), 2u);
  std::vector<io::FrameData> window = {log.read(0), log.read(1)};
  EXPECT_EQ(window[0].points(), 99229u);
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  const model::ModelGraph g = model::untrained_graph(cfg, 7);
  model::ModelOutput out;
  const double diff = compare(g, window, &out);
  EXPECT_LE(diff, 1e-4) << "max |flow difference| in metres";
  EXPECT_GT(out.sites, 20000u);
  std::printf("AV2 sample: %u sites, max |flow difference| Vulkan vs CPU %.3g m\n", out.sites, diff);
}

TEST_F(ModelGpuTest, FiveFrameGeneratedLogMatchesTheCpu) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 6;
  const auto frames = synth::make_scene(o);
  std::vector<io::FrameData> window;
  for (size_t i : model::window_indices(1, 5, frames.size())) window.push_back(frames[i]);  // clamped history
  model::ModelConfig cfg;
  const model::ModelGraph g = model::untrained_graph(cfg, 9);
  const double diff = compare(g, window);
  EXPECT_LE(diff, 1e-4);

  // Peak device memory of a fresh executor: with the slot plan (the default) against every layer kept.
  std::vector<model::LogFrame> lf;
  for (const auto& f : window) lf.push_back({f.lidar, f.ground_mask, f.pose});
  const model::ModelInput in = model::prepare_input(lf, cfg);
  uint64_t peak[2];
  for (int keep = 0; keep < 2; ++keep) {
    ctx().free_buffer_pool();  // neither run may count the other's freed buffers
    model::VulkanNetwork gpu(ctx(), g);
    gpu.run(in, keep == 1);
    peak[keep] = ctx().memory_peak();
  }
  EXPECT_LT(peak[0], peak[1]) << "sharing slot buffers should lower peak device memory";
}

// Buffers are sized once and reused while they fit (the workspace by role, everything else through the
// Context's buffer pool); the same input twice gives bitwise the same flow, and what a reused buffer held
// before never leaks into a result.
TEST_F(ModelGpuTest, LaterSamplesReuseBuffersAndRepeatsBitwise) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 3;
  const auto frames = synth::make_scene(o);
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  const model::ModelGraph g = model::untrained_graph(cfg, 4);
  auto window = [&](size_t i) {
    const std::vector<model::LogFrame> w = {{frames[i].lidar, frames[i].ground_mask, frames[i].pose},
                                            {frames[i + 1].lidar, frames[i + 1].ground_mask, frames[i + 1].pose}};
    return model::prepare_input(w, cfg);
  };
  const model::ModelInput a = window(0), b = window(1);
  ctx().free_buffer_pool();  // what earlier tests left there must not count as reuse
  model::VulkanNetwork gpu(ctx(), g);
  // The first sample also runs its pooling once to learn the sizes (model/vulkan_network.h), so the second
  // one's requests meet a pool shaped by a slightly different sample; from the third on they are alike.
  uint64_t allocs[4];
  model::ModelOutput out[4];
  const model::ModelInput* inputs[4] = {&a, &a, &a, &b};
  for (int i = 0; i < 4; ++i) {
    const uint64_t before = ctx().allocations();
    out[i] = gpu.run(*inputs[i]);
    allocs[i] = ctx().allocations() - before;
  }
  std::printf("device allocations per sample: %llu, the same again %llu and %llu, the next window %llu\n",
              (unsigned long long)allocs[0], (unsigned long long)allocs[1], (unsigned long long)allocs[2],
              (unsigned long long)allocs[3]);
  EXPECT_GT(allocs[0], 10u);
  // Not always 0: a request may take a slightly larger block that a later one of that class then misses.
  EXPECT_LE(allocs[1] * 10, allocs[0]) << "the same sizes again should allocate little";
  EXPECT_LE(allocs[2] * 20, allocs[0]) << "and then next to nothing";
  EXPECT_LE(allocs[3] * 4, allocs[0]) << "a similar sample should find most buffers in the pool";
  for (int i = 1; i < 3; ++i) {
    ASSERT_EQ(out[0].residual.size(), out[i].residual.size());
    EXPECT_TRUE(test::bitwise_equal(out[0].residual, out[i].residual));
  }

  ctx().free_buffer_pool();
  model::VulkanNetwork fresh(ctx(), g);
  const model::ModelOutput b_fresh = fresh.run(b);
  EXPECT_EQ(b_fresh.residual, out[3].residual) << "a reused buffer's old contents changed a result";

  const model::ModelOutput cpu1 = cpu::run_flow4d_cpu(g, a), cpu2 = cpu::run_flow4d_cpu(g, a);
  EXPECT_TRUE(test::bitwise_equal(cpu1.residual, cpu2.residual));
}

// --profile's per-sample counts: every dispatch it times is counted, the same input records the same
// commands again, and the host waits: one per sample (the results) once the sizes are guessed from the
// sample before; the first sample also waits for its own site counts, and so does every sample when the
// guesses are off (model/vulkan_network.h).
TEST_F(ModelGpuTest, ProfileCountsCommandsBarriersAndHostWaits) {
  if (!ctx().limits().timestamps) GTEST_SKIP() << "device has no timestamp queries";
  const test::TinyModel tiny = test::tiny_two_frame_model();
  model::VulkanNetwork gpu(ctx(), tiny.graph), exact(ctx(), tiny.graph);
  exact.set_guess_sizes(false);
  model::Profile first, second, third, exact_first, exact_second;
  for (auto [net, profile] :
       {std::pair{&gpu, &first}, {&gpu, &second}, {&gpu, &third}, {&exact, &exact_first}, {&exact, &exact_second}}) {
    net->set_profile(profile);
    net->run(tiny.input);
    EXPECT_EQ(profile->work.dispatches, profile->dispatches.size());
    EXPECT_GT(profile->work.barriers, 0u);
    EXPECT_LE(profile->work.barriers, profile->work.dispatches + profile->work.transfers);
    EXPECT_EQ(profile->size_misses, 0);
  }
  EXPECT_EQ(first.work.host_waits, 2u) << "the first sample waits for its sizes";
  EXPECT_EQ(second.work.host_waits, 1u);
  EXPECT_EQ(third.work.host_waits, 1u);
  EXPECT_EQ(third.work.dispatches, second.work.dispatches);
  EXPECT_EQ(third.work.barriers, second.work.barriers);
  EXPECT_GT(first.work.dispatches, second.work.dispatches) << "the first sample's voxelization and pooling run";
  EXPECT_EQ(exact_first.work.host_waits, 2u);
  EXPECT_EQ(exact_second.work.host_waits, 2u);
  EXPECT_EQ(exact_second.work.dispatches, exact_first.work.dispatches);
  EXPECT_NE(second.table().find("1.0 host waits"), std::string::npos) << second.table();
}

// On a device whose memory the host cannot map (forced here) the frames go through staged copies in the
// sample's submission (Sequence::upload): the same commands and the same flow, bit for bit.
TEST_F(ModelGpuTest, StagedFrameUploadsGiveTheSameFlow) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  vk::Context staged({.validation = true, .force_staging = true});
  model::VulkanNetwork direct(ctx(), tiny.graph), staging(staged, tiny.graph);
  model::Profile a, b;
  direct.set_profile(&a);
  staging.set_profile(&b);
  const model::ModelOutput x = direct.run(tiny.input), y = staging.run(tiny.input);
  EXPECT_EQ(b.work.dispatches, a.work.dispatches);
  EXPECT_GT(b.work.transfers, a.work.transfers) << "the frames should have been staged";
  EXPECT_TRUE(test::bitwise_equal(x.residual, y.residual));
  EXPECT_EQ(x.pc0_site, y.pc0_site);
  EXPECT_EQ(staged.validation_errors() + staged.validation_warnings(), 0u);
}

TEST_F(ModelGpuTest, DegenerateInputsGiveDefinedOutput) {
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  const model::ModelGraph g = model::untrained_graph(cfg, 2);
  model::VulkanNetwork gpu(ctx(), g);
  const std::array<float, 16> I = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  std::array<float, 16> moved = I;
  moved[3] = 0.5f;  // pc1 half a metre ahead: pose flow -0.5 m in x
  const std::vector<float> far = {100, 0, 0, 0, 200, 0, -80, -80, 1};
  const std::vector<float> some = {1, 2, 0.5f, 3, 4, 1, NAN, 0, 0, 2, 2, 0.2f};
  const std::vector<float> none;
  struct Case {
    const char* what;
    const std::vector<float>* pc0;
    const std::vector<float>* pc1;
  } cases[] = {{"every point out of range", &far, &far},
               {"empty pc0", &none, &some},
               {"empty pc1", &some, &none},
               {"a NaN point", &some, &some}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    const std::vector<model::LogFrame> frames = {{*c.pc0, {}, I}, {*c.pc1, {}, moved}};
    const model::ModelInput in = model::prepare_input(frames, cfg);
    const model::ModelOutput a = gpu.run(in), b = cpu::run_flow4d_cpu(g, in);
    const model::SceneFlow fa = model::compose_flow(*c.pc0, in, a), fb = model::compose_flow(*c.pc0, in, b);
    ASSERT_EQ(fa.flow.size(), c.pc0->size());
    EXPECT_LE(model::max_abs_diff(fa.flow, fb.flow), 1e-4);
    for (size_t i = 0; i < c.pc0->size() / 3; ++i) {
      const bool finite =
          std::isfinite((*c.pc0)[3 * i]) && std::isfinite((*c.pc0)[3 * i + 1]) && std::isfinite((*c.pc0)[3 * i + 2]);
      if (!finite) continue;
      EXPECT_TRUE(std::isfinite(fa.flow[3 * i])) << i;
      if (c.pc0 == &far) {
        EXPECT_FLOAT_EQ(fa.flow[3 * i], -0.5f) << "out of range: pose flow only";
      }
    }
  }
}

// The command, as a user runs it: bad input must give a clear message and a non-zero exit.
using CommandResult = test::CliRun;
test::CliRun flow4d(const std::string& args) { return test::run_cli(args); }

class InferCommandTest : public test::GpuTest {
 protected:
  void SetUp() override {
    test::GpuTest::SetUp();
    dir_ = temp_dir();
    log_ = (dir_ / "scene.h5").string();
    synth::SceneOptions o = synth::SceneOptions::tiny();
    o.frames = 3;
    o.azimuth_steps = 120;
    synth::write_log(log_, synth::make_scene(o), true);
  }
  void TearDown() override {
    fs::remove_all(dir_);
    test::GpuTest::TearDown();
  }
  fs::path dir_;
  std::string log_;
};

TEST_F(InferCommandTest, WritesFlowForEveryFrameWithASuccessor) {
  const std::string out = (dir_ / "out.h5").string(), trace = (dir_ / "trace.json").string();
  const CommandResult r =
      flow4d("infer --untrained --num-frames 2 --input " + log_ + " --output " + out + " --profile --trace " + trace);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("UNTRAINED"), std::string::npos) << "untrained weights must be announced";
  EXPECT_NE(r.out.find("4D network"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("peak device memory"), std::string::npos);
  io::LogReader in(log_);
  for (size_t i = 0; i + 1 < in.frames().size(); ++i) {
    const io::FlowFrame f = io::read_flow(out, in.frames()[i]);
    EXPECT_EQ(f.flow.size(), in.read(i).lidar.size()) << "row-aligned with the frame's lidar";
  }
  EXPECT_THROW(io::read_flow(out, in.frames().back()), Error) << "the last frame has no successor";
  std::ifstream t(trace);
  std::string json((std::istreambuf_iterator<char>(t)), {});
  EXPECT_NE(json.find("\"traceEvents\""), std::string::npos);
  EXPECT_NE(json.find("\"ph\": \"X\""), std::string::npos);

  // --trace alone times the run too: a trace of no events would read as a run that did nothing.
  const std::string alone = (dir_ / "alone.json").string();
  ASSERT_EQ(flow4d("infer --untrained --num-frames 2 --frames 0:1 --input " + log_ + " --output " +
                   (dir_ / "alone.h5").string() + " --trace " + alone)
                .status,
            0);
  std::ifstream ta(alone);
  EXPECT_NE(std::string((std::istreambuf_iterator<char>(ta)), {}).find("\"ph\": \"X\""), std::string::npos);

  // A 5-frame model over the whole log (windows share frames, read once) gives each frame exactly what a
  // run on that frame alone gives.
  const std::string all = (dir_ / "all.h5").string();
  ASSERT_EQ(flow4d("infer --untrained --backend cpu --input " + log_ + " --output " + all).status, 0);
  for (size_t i = 0; i + 1 < in.frames().size(); ++i) {
    const std::string one = (dir_ / ("one" + std::to_string(i) + ".h5")).string();
    const std::string range = std::to_string(i) + ":" + std::to_string(i + 1);
    ASSERT_EQ(
        flow4d("infer --untrained --backend cpu --frames " + range + " --input " + log_ + " --output " + one).status,
        0);
    EXPECT_EQ(io::read_flow(all, in.frames()[i]).flow, io::read_flow(one, in.frames()[i]).flow) << "frame " << i;
  }
}

// Every command that writes a file keeps an existing one unless --force is given, and never writes into
// an input even with it.
TEST_F(InferCommandTest, NoCommandReplacesAFileUnasked) {
  const std::string flow = (dir_ / "pose.h5").string();
  ASSERT_EQ(flow4d("infer --baseline pose --input " + log_ + " --output " + flow).status, 0);
  const std::string kept = (dir_ / "precious").string();
  auto reset = [&] { std::ofstream(kept, std::ios::trunc) << "precious"; };
  auto still_there = [&] {
    std::ifstream f(kept);
    std::string s;
    f >> s;
    return s == "precious";
  };
  const std::vector<std::string> commands = {
      "render --log " + log_ + " --png " + kept,
      "render --log " + log_ + " --png " + (dir_ / "ok.png").string() + " --ply " + kept,
      "eval --pred " + flow + " --gt " + log_ + " --json " + kept,
      "infer --baseline pose --input " + log_ + " --output " + (dir_ / "other.h5").string() + " --trace " + kept,
      "synth --out " + kept + " --frames 2",
  };
  for (const std::string& c : commands) {
    SCOPED_TRACE(c);
    fs::remove(dir_ / "ok.png");
    fs::remove(dir_ / "other.h5");
    reset();
    const CommandResult r = flow4d(c);
    EXPECT_EQ(r.status, 1) << r.out;
    EXPECT_NE(r.out.find("exists; pass --force"), std::string::npos) << r.out;
    EXPECT_TRUE(still_there());
    const CommandResult forced = flow4d(c + " --force");
    EXPECT_EQ(forced.status, 0) << forced.out;
    EXPECT_FALSE(still_there()) << "--force replaces it";
    if (c.find("ok.png") != std::string::npos) {
      EXPECT_GT(io::read_png((dir_ / "ok.png").string()).width, 0);
    }
  }
  for (const std::string& c : {"render --log " + log_ + " --png " + log_ + " --force",
                               "eval --pred " + flow + " --gt " + log_ + " --json " + flow + " --force"}) {
    const CommandResult r = flow4d(c);
    EXPECT_EQ(r.status, 1) << c << "\n" << r.out;
    EXPECT_NE(r.out.find("is the input"), std::string::npos) << r.out;
  }
  EXPECT_EQ(flow4d("eval --pred " + flow + " --gt " + log_).status, 0) << "the inputs are intact";
}

TEST_F(InferCommandTest, BadInputIsRefusedClearly) {
  const std::string out = (dir_ / "out.h5").string();
  {  // the output exists: kept without --force
    std::ofstream(out) << "precious";
    const CommandResult r = flow4d("infer --untrained --num-frames 2 --input " + log_ + " --output " + out);
    EXPECT_EQ(r.status, 1) << r.out;
    EXPECT_NE(r.out.find("--force"), std::string::npos) << r.out;
    std::ifstream f(out);
    std::string s;
    f >> s;
    EXPECT_EQ(s, "precious");
  }
  CommandResult r = flow4d("infer --untrained --input " + log_ + " --output " + log_ + " --force");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("is the input"), std::string::npos) << r.out;
  r = flow4d("infer --untrained --num-frames 2 --input " + log_ + " --output " + out + " --force --max-points 10");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("more than max_points = 10"), std::string::npos) << r.out;
  {
    std::ifstream f(out);
    std::string s;
    f >> s;
    EXPECT_EQ(s, "precious") << "a failed run, even with --force, leaves the old output as it was";
    for (const auto& e : fs::directory_iterator(fs::path(out).parent_path()))
      EXPECT_EQ(e.path().string().find(out + ".partial"), std::string::npos) << "and no partial file: " << e.path();
  }
  r = flow4d("infer --untrained --input " + (dir_ / "missing.h5").string() + " --output " + out + " --force");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("does not exist"), std::string::npos) << r.out;
  r = flow4d("infer --input " + log_ + " --output " + out + " --force");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("--weights is required"), std::string::npos) << r.out;

  // Weights: another model's frame count, and a truncated file.
  const std::string w = (dir_ / "w.safetensors").string();
  model::ModelConfig cfg;
  cfg.voxels.frames = 5;
  io::write_safetensors(w, model::random_flow4d_weights(1), model::metadata_for(cfg, "test"), true);
  r = flow4d("infer --weights " + w + " --num-frames 3 --input " + log_ + " --output " + out + " --force");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("are for 5 frames, --num-frames asked for 3"), std::string::npos) << r.out;
  fs::resize_file(w, fs::file_size(w) / 2);
  r = flow4d("infer --weights " + w + " --input " + log_ + " --output " + out + " --force");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("truncated"), std::string::npos) << r.out;

  // A log with a single frame has nothing to predict towards.
  const std::string one = (dir_ / "one.h5").string();
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 1;
  synth::write_log(one, synth::make_scene(o), true);
  r = flow4d("infer --untrained --input " + one + " --output " + out + " --force");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("needs at least 2"), std::string::npos) << r.out;
}

TEST_F(InferCommandTest, CheckComparesBothExecutors) {
  const std::string out = (dir_ / "out.h5").string();
  const CommandResult r =
      flow4d("infer --untrained --num-frames 2 --frames 0:1 --check --input " + log_ + " --output " + out);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("network_4D.STDB_1_2_1"), std::string::npos) << "a row per layer";
  EXPECT_NE(r.out.find("check: PASS"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace flow4d

namespace flow4d {
namespace {

// Vulkan guarantees only 128 invocations per workgroup: every kernel must fit such a device. Run the whole
// model on a Context capped that low and hold it to the CPU.
TEST(SmallDeviceTest, WholeModelWith128InvocationWorkgroups) {
  FLOW4D_REQUIRE_VULKAN();
  vk::Context small({.validation = true, .max_workgroup_invocations = 128});
  ASSERT_EQ(small.limits().max_workgroup_invocations, 128u);
  const test::TinyModel tiny = test::tiny_two_frame_model();
  const model::ModelGraph& g = tiny.graph;
  const model::ModelInput& in = tiny.input;
  model::VulkanNetwork gpu(small, g);
  const model::ModelOutput a = gpu.run(in, true), b = cpu::run_flow4d_cpu(g, in, true);
  EXPECT_EQ(a.pc0_site, b.pc0_site);
  for (const auto& l : model::compare_layers(g, a, b)) EXPECT_LE(l.max_rel, 1e-4) << l.name;
  EXPECT_EQ(small.kernel(shaders::scan_blocks).local_size_x(), 128u);
  EXPECT_EQ(small.validation_errors(), 0u);
  EXPECT_EQ(small.validation_warnings(), 0u);
}

}  // namespace
}  // namespace flow4d
