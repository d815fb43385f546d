// The Vulkan executor records a sample at sizes guessed from the sample before, so the sample is one
// submission and one host wait (model/vulkan_network.h). Whatever the guesses were (just right, far too
// large, too small, so that the sample is recorded again), every result must be bit for bit the one
// recorded at the exact sizes, and the rows past the real sites must never reach a real one.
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

// Every `keep`-th point of each frame (keep 0: no points at all).
model::ModelInput thinned(const model::ModelInput& in, size_t keep) {
  model::ModelInput out = in;
  for (size_t t = 0; t < in.points.size(); ++t) {
    out.points[t].clear();
    for (size_t i = 0; keep > 0 && 3 * i < in.points[t].size(); i += keep)
      out.points[t].insert(out.points[t].end(), in.points[t].begin() + 3 * i, in.points[t].begin() + 3 * i + 3);
  }
  out.pc0_kept.resize(out.pc0_model_points());
  return out;
}

// Moves every point `dx` metres along x (another scene of about the same size).
model::ModelInput shifted(const model::ModelInput& in, float dx) {
  model::ModelInput out = in;
  for (auto& frame : out.points)
    for (size_t i = 0; i < frame.size(); i += 3) frame[i] += dx;
  return out;
}

class GuessedSizesTest : public test::GpuTest {};

TEST_F(GuessedSizesTest, EverySampleMatchesItsExactRecordingBitwise) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  const model::ModelInput& a = tiny.input;
  const model::ModelInput b = shifted(a, 1.3f), half = thinned(a, 2), eighth = thinned(a, 8);
  struct Step {
    const char* what;
    const model::ModelInput* in;
    bool keep_layers;
  } steps[] = {{"first", &a, false},          {"the same again", &a, false},
               {"another scene", &b, true},   {"half the points", &half, false},
               {"an eighth", &eighth, false}, {"all again: outgrows", &a, true},
               {"the other again", &b, false}};
  for (bool half_storage : {false, true}) {
    if (half_storage && !ctx().info().storage_buffer_16bit) continue;
    SCOPED_TRACE(half_storage ? "fp16" : "fp32");
    model::VulkanNetwork guessing(ctx(), tiny.graph, half_storage), exact(ctx(), tiny.graph, half_storage);
    guessing.set_guess_sizes(true);
    exact.set_guess_sizes(false);
    for (const Step& s : steps) {
      SCOPED_TRACE(s.what);
      test::expect_same_output(guessing.run(*s.in, s.keep_layers), exact.run(*s.in, s.keep_layers));
    }
    EXPECT_GE(guessing.size_misses(), 1) << "an eighth of the points, then all of them, must outgrow the guesses";
    EXPECT_EQ(exact.size_misses(), 0);
  }
}

// A later sample, and another scene, take the first sample's pipelines: a spec constant that followed a
// sample's sizes would make a device that compiles at the first dispatch (lavapipe: 0.1-2.5 s a pipeline)
// compile in the middle of a run. A Context of its own, so no other test's pipelines hide a new one.
TEST_F(GuessedSizesTest, LaterSamplesBuildNoPipelineTheFirstDidNot) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  vk::Context own(vk::ContextOptions{.validation = true, .poison_buffers = true, .runtime = test::runtime()});
  model::VulkanNetwork net(own, tiny.graph);
  net.set_guess_sizes(true);
  net.run(tiny.input);
  const size_t after_first = own.kernels_built();
  EXPECT_GT(after_first, 20u);
  net.run(tiny.input);
  net.run(shifted(tiny.input, 1.3f));
  EXPECT_EQ(own.kernels_built(), after_first);
  EXPECT_EQ(own.validation_errors(), 0u);
}

// A sample a level outgrows is recorded again: two host waits, said in the profile, and the next sample
// at its sizes is one wait again. Inputs with no sites at all guess sizes for nothing.
TEST_F(GuessedSizesTest, OutgrownAndEmptySamples) {
  if (!ctx().limits().timestamps) GTEST_SKIP() << "device has no timestamp queries";
  const test::TinyModel tiny = test::tiny_two_frame_model();
  const model::ModelInput& a = tiny.input;
  const model::ModelInput none = thinned(a, 0), out_of_range = shifted(a, 1000.0f);
  model::VulkanNetwork guessing(ctx(), tiny.graph), exact(ctx(), tiny.graph);
  guessing.set_guess_sizes(true);
  exact.set_guess_sizes(false);
  for (const model::ModelInput* in : {&a, &none, &out_of_range, &none}) {
    const model::ModelOutput g = guessing.run(*in), e = exact.run(*in);
    EXPECT_EQ(g.sites, e.sites);
    EXPECT_EQ(g.pc0_site, e.pc0_site);
    EXPECT_TRUE(test::bitwise_equal(g.residual, e.residual));
  }
  EXPECT_EQ(guessing.run(none).sites, 0u);
  EXPECT_EQ(guessing.size_misses(), 0) << "fewer sites than guessed is never a miss";
  model::Profile grown, again;
  guessing.set_profile(&grown);
  test::expect_same_output(guessing.run(a), exact.run(a));
  EXPECT_EQ(grown.size_misses, 1);
  EXPECT_EQ(grown.samples, 1);
  EXPECT_EQ(grown.work.host_waits, 2u) << "the outgrown recording, then the one that fits";
  EXPECT_NE(grown.table().find("recorded twice"), std::string::npos) << grown.table();
  guessing.set_profile(&again);
  test::expect_same_output(guessing.run(a), exact.run(a));
  EXPECT_EQ(again.size_misses, 0);
  EXPECT_EQ(again.work.host_waits, 1u);
}

}  // namespace
}  // namespace flow4d
