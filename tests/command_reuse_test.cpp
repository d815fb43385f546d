// The Vulkan executor keeps a sample's command buffer and runs it again for the samples after it that fit
// (model/vulkan_network.h: set_reuse_commands), writing only their points and poses. A replayed sample
// must come out bit for bit as the same sample recorded by an executor that never reuses, whose frames
// are not padded either; a sample that does not fit must be recorded, and come out the same way.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "model/profile.h"
#include "model/vulkan_network.h"
#include "tests/bitwise.h"
#include "tests/gpu_test.h"
#include "tests/same_output.h"
#include "tests/tiny_model.h"

namespace flow4d {
namespace {

// The input with the last `drop` points of every frame gone and every pose moved `dx` metres along x:
// the next sweep of about the same size, seen from a little further on.
model::ModelInput next_sweep(const model::ModelInput& in, size_t drop, float dx) {
  model::ModelInput out = in;
  for (auto& frame : out.points) frame.resize(frame.size() - 3 * std::min(drop, frame.size() / 3));
  for (auto& T : out.to_reference) T.m[0][3] += dx;
  out.pc0_kept.resize(out.pc0_model_points());
  return out;
}

// Every point of every frame twice, the copy 0.3 m higher: more points than a recording's padding holds.
model::ModelInput doubled(const model::ModelInput& in) {
  model::ModelInput out = in;
  for (auto& frame : out.points) {
    const size_t n = frame.size();
    for (size_t i = 0; i < n; i += 3) frame.insert(frame.end(), {frame[i], frame[i + 1], frame[i + 2] + 0.3f});
  }
  out.pc0_kept.resize(out.pc0_model_points());
  return out;
}

// Every point moved up to 0.3 m in x and y by a fixed pseudo-random pattern: as many points, spread over
// more voxels than the sample before had sites.
model::ModelInput scattered(const model::ModelInput& in) {
  model::ModelInput out = in;
  uint32_t state = 12345;
  auto next = [&] { return float((state = state * 1664525u + 1013904223u) >> 8) / float(1 << 24) - 0.5f; };
  for (auto& frame : out.points)
    for (size_t i = 0; i < frame.size(); i += 3) {
      frame[i] += 0.6f * next();
      frame[i + 1] += 0.6f * next();
    }
  return out;
}

class CommandReuseTest : public test::GpuTest {};

TEST_F(CommandReuseTest, ReplayedSamplesMatchRecordedOnesBitwise) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  std::vector<model::ModelInput> stream = {tiny.input};
  for (int i = 1; i <= 4; ++i) stream.push_back(next_sweep(tiny.input, size_t(3 * i), 0.07f * float(i)));
  for (bool half_storage : {false, true}) {
    if (half_storage && !ctx().info().storage_buffer_16bit) continue;
    SCOPED_TRACE(half_storage ? "fp16" : "fp32");
    model::VulkanNetwork reusing(ctx(), tiny.graph, half_storage), recording(ctx(), tiny.graph, half_storage);
    recording.set_reuse_commands(false);
    for (size_t i = 0; i < stream.size(); ++i) {
      SCOPED_TRACE("sample " + std::to_string(i));
      const model::ModelOutput r = reusing.run(stream[i]), e = recording.run(stream[i]);
      test::expect_same_output(r, e);
      if (i > 0) {
        EXPECT_FALSE(test::bitwise_equal(r.residual, reusing.run(stream[i - 1]).residual))
            << "the samples should differ";
      }
    }
    // The first sample learns its sizes (two waits), the second is recorded at them and kept; the rest,
    // and the earlier ones asked again, replay it.
    EXPECT_EQ(reusing.replays(), int(2 * stream.size() - 3));
    EXPECT_EQ(recording.replays(), 0);
    // With every layer kept, the sample is recorded once (the keeping is part of the recording) and then replayed.
    test::expect_same_output(reusing.run(stream[3], true), recording.run(stream[3], true));
    test::expect_same_output(reusing.run(stream[4], true), recording.run(stream[4], true));
    EXPECT_EQ(reusing.replays(), int(2 * stream.size() - 2));
  }
}

// Samples that do not fit the kept recording are recorded, not replayed: one with more points than the
// padding, one with far fewer (the padding would cost more than recording), and one of no points.
TEST_F(CommandReuseTest, SamplesThatDoNotFitAreRecorded) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  const model::ModelInput& a = tiny.input;
  const model::ModelInput more = doubled(a), fewer = next_sweep(a, a.points[0].size() / 6, 0.0f),
                          none = next_sweep(a, SIZE_MAX, 0.0f);
  model::VulkanNetwork reusing(ctx(), tiny.graph), recording(ctx(), tiny.graph);
  recording.set_reuse_commands(false);
  for (const model::ModelInput* in : {&a, &a, &a}) test::expect_same_output(reusing.run(*in), recording.run(*in));
  ASSERT_EQ(reusing.replays(), 1);
  for (const model::ModelInput* in : {&more, &fewer, &none, &a}) {
    const int before = reusing.replays();
    test::expect_same_output(reusing.run(*in), recording.run(*in));
    EXPECT_EQ(reusing.replays(), before) << "a sample that does not fit was replayed";
  }
  EXPECT_EQ(reusing.run(none).sites, 0u);
  // A replay whose levels outgrow the kept sizes is found out once it has run, and recorded again.
  for (int i = 0; i < 2; ++i) test::expect_same_output(reusing.run(a), recording.run(a));
  const int replays = reusing.replays(), misses = reusing.size_misses();
  const model::ModelInput spread = scattered(a);
  test::expect_same_output(reusing.run(spread), recording.run(spread));
  EXPECT_EQ(reusing.replays(), replays) << "a replay that had to be recorded again counted as one";
  EXPECT_EQ(reusing.size_misses(), misses + 1) << "the scattered points should outgrow the last sample's sites";
}

// What the profile says of a replayed sample: one host wait, no recording time, the same dispatches as
// the recorded sample it replays (counted again, since they ran again), and the replay itself.
TEST_F(CommandReuseTest, TheProfileCountsAReplayAsItsRecording) {
  if (!ctx().limits().timestamps) GTEST_SKIP() << "device has no timestamp queries";
  const test::TinyModel tiny = test::tiny_two_frame_model();
  model::VulkanNetwork net(ctx(), tiny.graph);
  net.run(tiny.input);
  model::Profile recorded, replayed;
  net.set_profile(&recorded);
  net.run(tiny.input);
  net.set_profile(&replayed);
  net.run(next_sweep(tiny.input, 2, 0.1f));
  EXPECT_EQ(recorded.replays, 0);
  EXPECT_EQ(replayed.replays, 1);
  EXPECT_EQ(replayed.samples, 1);
  EXPECT_EQ(replayed.work.host_waits, 1u);
  EXPECT_EQ(replayed.work.dispatches, recorded.work.dispatches);
  EXPECT_EQ(replayed.work.barriers, recorded.work.barriers);
  EXPECT_EQ(replayed.dispatches.size(), recorded.dispatches.size());
  EXPECT_GT(recorded.record_ms, 0.0);
  EXPECT_EQ(replayed.record_ms, 0.0);
  EXPECT_NE(replayed.table().find("ran a kept command buffer"), std::string::npos) << replayed.table();
}

}  // namespace
}  // namespace flow4d
