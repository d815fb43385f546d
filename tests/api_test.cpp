// The public C++ API as a user calls it: Model, Engine::predict, predict_log over a FrameSource and a
// FlowSink, the backends against each other, and bad input refused with a message.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>

#include "flow4d/engine.h"
#include "flow4d/error.h"
#include "flow4d/log.h"
#include "synth/lidar_scene.h"
#include "tests/gpu_test.h"

namespace flow4d {
namespace {

std::vector<Frame> scene_frames(int n, uint32_t seed) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = n;
  o.seed = seed;
  std::vector<Frame> out;
  for (auto& f : synth::make_scene(o)) out.push_back({f.timestamp, f.lidar, f.pose, f.ground_mask});
  return out;
}

std::vector<FrameView> views(const std::vector<Frame>& frames, size_t first, size_t count) {
  std::vector<FrameView> v;
  for (size_t i = first; i < first + count; ++i) v.push_back(frames[i].view());
  return v;
}

TEST(ApiTest, ModelInfoDescribesTheWeights) {
  const ModelInfo i = Model::untrained(3, 2).info();
  EXPECT_EQ(i.frames, 3u);
  EXPECT_EQ(i.grid[0], 512u);
  EXPECT_EQ(i.grid[3], 3u);
  EXPECT_FLOAT_EQ(i.voxel_size, 0.2f);
  EXPECT_GT(i.parameters, 4000000u);
  EXPECT_GT(i.convs, 50u);
  EXPECT_TRUE(i.untrained);
  EXPECT_THROW(Model::untrained(1), Error);
  try {
    Model::load("/nonexistent/w.safetensors");
    FAIL() << "a missing file must throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/w.safetensors"), std::string::npos) << e.what();
  }
}

// predict_log over a MemorySource equals predict on the windows it should have built (clamped history),
// and never touches the caller's frames.
TEST(ApiTest, PredictLogEqualsPredictOnClampedWindows) {
  const std::vector<Frame> frames = scene_frames(4, 3);
  const std::vector<Frame> before = frames;
  Engine engine(Model::untrained(3), {.backend = Backend::Cpu});
  MemorySource source(frames);
  MemorySink sink;
  const LogSummary s = predict_log(engine, source, sink);
  ASSERT_EQ(s.frames, 3u);
  ASSERT_TRUE(sink.committed);
  ASSERT_EQ(sink.predictions.size(), 3u);
  const std::vector<size_t> window0 = {0, 0, 1}, window2 = {1, 2, 3};
  for (const auto& [target, idx] : {std::pair{0, window0}, std::pair{2, window2}}) {
    std::vector<FrameView> w;
    for (size_t i : idx) w.push_back(frames[i].view());
    const Prediction p = engine.predict(w);
    EXPECT_EQ(p.timestamp, frames[target].timestamp);
    EXPECT_EQ(p.size(), frames[target].size());
    EXPECT_EQ(p.flow, sink.predictions[target].flow) << "target " << target;
    EXPECT_EQ(p.is_dynamic, sink.predictions[target].is_dynamic);
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].points, before[i].points);
    EXPECT_EQ(frames[i].ground, before[i].ground);
  }
  LogOptions one{.first = 1, .last = 2};
  MemorySink sink1;
  EXPECT_EQ(predict_log(engine, source, sink1, one).frames, 1u);
  EXPECT_EQ(sink1.predictions[0].flow, sink.predictions[1].flow);
}

// The pose baseline is ego motion only, and on a scene whose points all lie outside the range the network
// adds nothing either, with a warning.
TEST(ApiTest, PoseFlowAndEmptyRange) {
  const std::vector<Frame> frames = scene_frames(2, 5);
  Engine pose(Model::untrained(2), {.backend = Backend::PoseFlow});
  const Prediction p = pose.predict(views(frames, 0, 2));
  size_t dynamic = 0;
  for (uint8_t d : p.is_dynamic) dynamic += d;
  EXPECT_EQ(dynamic, 0u);
  EXPECT_EQ(p.sites, 0u);
  // Nothing was timed without EngineOptions::profile: a trace would be empty, so it is refused.
  EXPECT_THROW(pose.write_trace(::testing::TempDir() + "flow4d_untimed_trace.json"), Error);

  std::vector<Frame> far = frames;
  for (auto& f : far)
    for (size_t i = 0; i < f.points.size(); i += 3) f.points[i] += 1000.0f;
  Engine cpu(Model::untrained(2), {.backend = Backend::Cpu});
  const Prediction q = cpu.predict(views(far, 0, 2));
  EXPECT_EQ(q.sites, 0u);
  ASSERT_EQ(q.warnings.size(), 1u);
  EXPECT_NE(q.warnings[0].find("inside the model's range"), std::string::npos) << q.warnings[0];
}

// Empty sweeps and non-finite points are not errors: an empty frame gives an empty prediction, and a point
// with a NaN or Inf coordinate stays out of the network, gets NaN flow, and is counted in a warning.
TEST(ApiTest, EmptySweepsAndNonFinitePoints) {
  std::vector<Frame> frames = scene_frames(2, 9);
  Engine engine(Model::untrained(2), {.backend = Backend::Cpu});
  std::vector<Frame> empty = frames;
  empty[0].points.clear();
  empty[0].ground.clear();
  const Prediction e = engine.predict(views(empty, 0, 2));
  EXPECT_EQ(e.size(), 0u);
  EXPECT_TRUE(e.flow.empty());
  frames[0].points[3 * 5 + 1] = NAN;
  frames[0].points[3 * 8] = INFINITY;
  const Prediction p = engine.predict(views(frames, 0, 2));
  EXPECT_TRUE(std::isnan(p.flow[3 * 5 + 1]));
  ASSERT_FALSE(p.warnings.empty());
  EXPECT_NE(p.warnings[0].find("has 2 point(s) with non-finite coordinates"), std::string::npos) << p.warnings[0];
  EXPECT_TRUE(std::isfinite(p.flow[3 * 6]));
}

TEST(ApiTest, BadInputIsRefusedWithAMessage) {
  std::vector<Frame> frames = scene_frames(2, 6);
  Engine engine(Model::untrained(2), {.backend = Backend::Cpu, .max_points = 100000});
  auto message = [&](const std::vector<Frame>& f, size_t count) {
    try {
      engine.predict(views(f, 0, count));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(frames, 1).find("windows of 2 frames, got 1"), std::string::npos);
  std::vector<Frame> bad = frames;
  bad[1].points.pop_back();
  EXPECT_NE(message(bad, 2).find("must be N x 3"), std::string::npos);
  bad = frames;
  bad[0].ground.pop_back();
  EXPECT_NE(message(bad, 2).find("ground mask has"), std::string::npos);
  bad = frames;
  bad[0].pose[3] = NAN;
  EXPECT_NE(message(bad, 2).find("pose is not finite"), std::string::npos);
  // Poses that are finite but not rigid would give finite nonsense: all zeros, a scaled rotation, a
  // projective bottom row, a huge rotation.
  for (const auto& [edit, want] : std::vector<std::pair<std::function<void(std::array<float, 16>&)>, std::string>>{
           {[](auto& p) { p.fill(0); }, "bottom row"},
           {[](auto& p) {
              for (int i : {0, 1, 2, 4, 5, 6, 8, 9, 10}) p[i] *= 2;
            },
            "not rigid"},
           {[](auto& p) { p[12] = 1, p[13] = 2, p[14] = 3, p[15] = 0; }, "bottom row"},
           {[](auto& p) { p[0] = 1e30f; }, "not rigid"}}) {
    bad = frames;
    edit(bad[1].pose);
    EXPECT_NE(message(bad, 2).find(want), std::string::npos) << message(bad, 2);
  }
  Engine small(Model::untrained(2), {.backend = Backend::Cpu, .max_points = 10});
  try {
    small.predict(views(frames, 0, 2));
    FAIL() << "max_points must be enforced";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("more than max_points = 10"), std::string::npos) << e.what();
  }
  EXPECT_THROW(backend_from_string("cuda"), Error);
  MemorySource one({frames[0]});
  MemorySink sink;
  EXPECT_THROW(predict_log(engine, one, sink), Error);
  EXPECT_FALSE(sink.committed);
}

// The library names its backends (the CLI's --backend and Python's backend= take them from here): each
// name is a Backend, and the ones that need no device start and say what they run on.
TEST(ApiTest, TheLibraryListsItsBackends) {
  const std::vector<std::string> names = backend_names();
  EXPECT_EQ(names, (std::vector<std::string>{"vulkan", "cpu", "pose"}));
  for (const std::string& name : names) EXPECT_EQ(to_string(backend_from_string(name)), name);
  EXPECT_NE(Engine(Model::untrained(2), {.backend = Backend::Cpu}).device_name().find("CPU executor"),
            std::string::npos);
  EXPECT_EQ(Engine(Model::untrained(2), {.backend = Backend::PoseFlow}).device_name(), "pose flow (no network)");
  for (Backend b : {Backend::Cpu, Backend::PoseFlow}) {
    try {
      Engine(Model::untrained(2), {.backend = b, .precision = Precision::FP16});
      FAIL() << to_string(b) << " accepted fp16";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("is a Vulkan path"), std::string::npos) << e.what();
    }
  }
}

// Vulkan against the CPU reference through the API, with the built-in check and the profile.
TEST(ApiTest, VulkanMatchesCpuAndReportsCheckAndStages) {
  FLOW4D_REQUIRE_VULKAN();
  const std::vector<Frame> frames = scene_frames(2, 8);
  Engine gpu(Model::untrained(2, 4), {.backend = Backend::Vulkan, .check = true, .profile = true});
  Engine cpu(Model::untrained(2, 4), {.backend = Backend::Cpu});
  const Prediction a = gpu.predict(views(frames, 0, 2)), b = cpu.predict(views(frames, 0, 2));
  ASSERT_EQ(a.flow.size(), b.flow.size());
  double worst = 0;
  for (size_t i = 0; i < a.flow.size(); ++i) worst = std::max(worst, double(std::abs(a.flow[i] - b.flow[i])));
  EXPECT_LE(worst, 1e-4);
  ASSERT_TRUE(a.check.has_value());
  EXPECT_TRUE(a.check->passed);
  EXPECT_LE(a.check->flow_max_abs, 1e-4);
  EXPECT_GT(a.check->layers.size(), 90u);
  EXPECT_FALSE(a.stages.empty());
  EXPECT_NE(gpu.profile_table().find("4D network"), std::string::npos);
  EXPECT_EQ(gpu.validation_errors(), 0u);
  EXPECT_FALSE(b.check.has_value());
}

}  // namespace
}  // namespace flow4d
