// Ground segmentation: the CPU definition on scenes whose ground is known (a plane, generated logs, the
// AV2 sample's map-based mask), and the GPU path against it, bit for bit, from 0 points to an AV2-sized sweep;
// the check of its parameters in every entry point, and pose_flow's check of its poses (the fuzzer's
// `params` harness reads both).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <random>

#include "flow4d/engine.h"
#include "flow4d/metrics.h"
#include "host_ref/ground_segmentation.h"
#include "formats/h5log.h"
#include "ops/ground_segmentation.h"
#include "synth/lidar_scene.h"
#include "tests/error_of.h"
#include "tests/gpu_test.h"

namespace flow4d {
namespace {

const std::string kAv2 = std::string(FLOW4D_SHARED_DIR) + "/data/av2_sample/7fab2350-7eaf-3b7e-a39d-6937a4c1bede.h5";

// Intersection over union of the ground class.
double ground_iou(std::span<const uint8_t> got, std::span<const uint8_t> want) {
  size_t inter = 0, uni = 0;
  for (size_t i = 0; i < got.size(); ++i) inter += got[i] && want[i], uni += got[i] || want[i];
  return uni ? double(inter) / double(uni) : 1.0;
}

TEST(GroundDefinitionTest, OrderedKeysSortLikeFloats) {
  const float v[] = {-INFINITY, -1e30f, -2.5f, -1e-30f, -0.0f, 0.0f, 1e-30f, 0.5f, 3.0f, 1e30f, INFINITY};
  for (size_t i = 0; i + 1 < std::size(v); ++i) {
    EXPECT_LE(ref::ordered_key(v[i]), ref::ordered_key(v[i + 1])) << v[i];
    EXPECT_EQ(ref::from_ordered_key(ref::ordered_key(v[i])), v[i]);
  }
}

TEST(GroundDefinitionTest, BinsFollowTheirEdgesExactly) {
  ref::GroundParams p;
  const std::vector<float> b = ref::segment_boundaries(p);
  EXPECT_EQ(ref::ground_bin(0, 0, p, b), -1) << "the origin has no direction";
  EXPECT_EQ(ref::ground_bin(NAN, 1, p, b), -1);
  EXPECT_EQ(ref::ground_bin(200, 0, p, b), -1) << "beyond max_range";
  // On the +x axis (angle 0: boundary M / 2), r = 2.0 exactly starts range bin 4 of 0.5 m bins.
  const int axis = int(p.segments / 2) * int(p.bins());
  EXPECT_EQ(ref::ground_bin(2.0f, 0, p, b), axis + 4);
  EXPECT_EQ(ref::ground_bin(std::nextafter(2.0f, 0.0f), 0, p, b), axis + 3);
  EXPECT_EQ(ref::ground_bin(-3, -1e-6f, p, b), 0 * int(p.bins()) + 6) << "just past -pi is segment 0";
}

TEST(GroundDefinitionTest, FlatGroundWithObstacles) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-40, 40), h(0.3f, 2.0f);
  std::vector<float> xyz;
  std::vector<uint8_t> truth;
  for (int i = 0; i < 20000; ++i) {
    const float x = u(rng), y = u(rng);
    const bool box = std::fmod(std::abs(x), 10.0f) < 2.0f && std::fmod(std::abs(y), 10.0f) < 2.0f;
    xyz.insert(xyz.end(), {x, y, -1.73f + (box ? h(rng) : 0.02f * std::sin(x))});
    truth.push_back(!box);
  }
  const auto got = ref::segment_ground(xyz, {});
  EXPECT_GE(ground_iou(got, truth), 0.94);  // 0.946 with the defaults (sparse: 20 k points over 80 x 80 m)
}

TEST(GroundDefinitionTest, GeneratedLogsGroundIsFound) {
  synth::SceneOptions o = synth::SceneOptions::av2();
  o.frames = 1;
  const io::FrameData f = synth::make_scene(o)[0];
  ref::GroundParams p;
  p.ground_z = 0;  // generated logs are in the ego frame: the ground is z = 0
  const double iou = ground_iou(ref::segment_ground(f.lidar, p), f.ground_mask);
  std::printf("generated scene: ground IoU %.4f over %zu points\n", iou, f.points());
  EXPECT_GE(iou, 0.92);  // 0.930 when the defaults were chosen (0.943 with the line fits alone)
}

// The AV2 mask comes from the map's ground height, not from the points; line fits and the cell refinement
// reach 0.938 and 0.941 IoU against it on the two frames (0.896 and 0.897 with the line fits alone), short
// of the 0.95 the project aims for. This bound catches a regression, not the aim.
TEST(GroundDefinitionTest, Av2SampleAgreesWithItsMapBasedMask) {
  if (!std::filesystem::exists(kAv2)) GTEST_SKIP() << "optional data absent: " << kAv2;
  const io::LogReader log(kAv2);
  ref::GroundParams p;
  p.ground_z = 0;  // AV2 sweeps are in the ego frame
  for (size_t i = 0; i < log.frames().size(); ++i) {
    const io::FrameData f = log.read(i);
    const double iou = ground_iou(ref::segment_ground(f.lidar, p), f.ground_mask);
    std::printf("AV2 sample frame %s: ground IoU %.4f over %zu points\n", f.timestamp.c_str(), iou, f.points());
    EXPECT_GE(iou, 0.93);
  }
}

// A few points on a plane 1.73 m below the origin, for the parameter checks.
std::vector<float> few_points() {
  std::vector<float> xyz;
  for (int i = 1; i <= 50; ++i) xyz.insert(xyz.end(), {0.7f * float(i), 0.3f * float(i % 7), -1.73f});
  return xyz;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Each field that is not finite or out of its range is refused by name and value (before: NaN ground_z,
// NaN threshold or bin_size = 0 marked nothing as ground; bin_size = -1 threw std::bad_alloc).
TEST(GroundParamsTest, EveryBadFieldIsRefusedByNameAndValue) {
  const std::vector<std::pair<std::function<void(GroundParams&)>, std::string>> cases = {
      {[](GroundParams& p) { p.segments = 2; }, "segments 2 must be 3 .. 4096"},
      {[](GroundParams& p) { p.segments = 5000; }, "segments 5000"},
      {[](GroundParams& p) { p.bin_size = 0; }, "bin_size 0 m must be > 0"},
      {[](GroundParams& p) { p.bin_size = -1; }, "bin_size -1 m"},
      {[](GroundParams& p) { p.bin_size = NAN; }, "bin_size nan m"},
      {[](GroundParams& p) { p.bin_size = 200; }, "bin_size 200 m is wider than max_range 120 m"},
      {[](GroundParams& p) { p.max_range = 0; }, "max_range 0 m"},
      {[](GroundParams& p) { p.max_range = 1e9f; }, "max_range 1e+09 m must be > 0 and at most 10000 m"},
      {[](GroundParams& p) { p.max_range = INFINITY; }, "max_range inf m"},
      {[](GroundParams& p) { p.ground_z = NAN; }, "ground_z nan m must be finite"},
      {[](GroundParams& p) { p.ground_z = -INFINITY; }, "ground_z -inf m"},
      {[](GroundParams& p) { p.max_start_offset = -0.1f; }, "max_start_offset -0.1 m must be >= 0"},
      {[](GroundParams& p) { p.max_slope = NAN; }, "max_slope nan"},
      {[](GroundParams& p) { p.max_fit_error = INFINITY; }, "max_fit_error inf m"},
      {[](GroundParams& p) { p.max_step = NAN; }, "max_step nan m"},
      {[](GroundParams& p) { p.max_gap = -3; }, "max_gap -3 m"},
      {[](GroundParams& p) { p.threshold = NAN; }, "threshold nan m"},
      {[](GroundParams& p) { p.refine_cell = -2; }, "refine_cell -2 m must be > 0"},
      {[](GroundParams& p) { p.refine_cell = NAN; }, "refine_cell nan m"},
      {[](GroundParams& p) { p.refine_band = NAN; }, "refine_band nan m"},
  };
  const std::vector<float> xyz = few_points();
  for (const auto& [change, words] : cases) {
    GroundParams p;
    change(p);
    const std::string e = test::error_of([&] { check_ground_params(p); });
    EXPECT_TRUE(contains(e, "ground segmentation: " + words)) << e;
    EXPECT_EQ(test::error_of([&] { segment_ground(xyz, p); }), e);
    EXPECT_EQ(test::error_of([&] { ref::segment_boundaries(p); }), e) << "the GPU path's first step";
  }
}

// Grids too large to allocate or walk are refused at once, with the fix named (before: refine_cell = 0.01
// took 23.6 s and 6.8 GB on 5 k points; 1e-3 threw std::bad_alloc).
TEST(GroundParamsTest, GridsTooLargeAreRefusedAtOnceWithTheFix) {
  const std::vector<std::pair<std::function<void(GroundParams&)>, std::string>> cases = {
      {[](GroundParams& p) { p.refine_cell = 1e-3f; },
       "refine_cell 0.001 m over max_range 120 m makes 240000 x 240000 cells (limit 4194304"},
      {[](GroundParams& p) { p.refine_cell = 0.01f; }, "24000 x 24000 cells"},
      {[](GroundParams& p) { p.refine_cell = 1e-40f; }, "raise refine_cell, lower max_range, or set refine_cell = 0"},
      {[](GroundParams& p) { p.bin_size = 1e-6f; }, "bin_size 1e-06 m over max_range 120 m makes "},
      {[](GroundParams& p) { p.bin_size = 1e-6f; }, " range bins per segment (limit 8192): raise bin_size"},
      {[](GroundParams& p) { p.segments = 4096, p.bin_size = 0.02f; },
       "segments 4096 x 6000 range bins (bin_size 0.02 m over max_range 120 m) make 24576000 bins (limit 4194304): "
       "lower segments"},
      {[](GroundParams& p) { p.max_range = 9000, p.refine_cell = 0; }, "makes 18000 range bins per segment"},
  };
  const std::vector<float> xyz = few_points();
  for (const auto& [change, words] : cases) {
    GroundParams p;
    change(p);
    const auto t0 = std::chrono::steady_clock::now();
    const std::string e = test::error_of([&] { segment_ground(xyz, p); });
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_TRUE(contains(e, "ground segmentation: ")) << e;
    EXPECT_TRUE(contains(e, words)) << e;
    EXPECT_LT(ms, 100.0) << e;
  }
}

// The defaults, the documented settings and grids just inside every limit pass, and a call at the limits
// stays small: the bound is on the set-up, whatever the points.
TEST(GroundParamsTest, DefaultsAndGridsAtTheLimitsPass) {
  const std::vector<float> xyz = few_points();
  GroundParams vehicle;
  vehicle.ground_z = 0;
  GroundParams coarse;
  coarse.refine_cell = 0;
  for (const GroundParams& p : {GroundParams{}, vehicle, coarse})
    EXPECT_EQ(test::error_of([&] { check_ground_params(p); }), "no error");
  GroundParams edge;  // 512 x 8192 bins = 4194304, 2034 x 2034 = 4137156 cells
  edge.segments = 512;
  edge.bin_size = 120.0f / 8192;
  edge.refine_cell = 0.118f;
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<uint8_t> mask = segment_ground(xyz, edge);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("segment_ground at the grid limits (%u x %u bins, %u^2 cells): %.0f ms\n", edge.segments, edge.bins(),
              edge.cells(), ms);
  EXPECT_EQ(mask.size(), xyz.size() / 3);
  EXPECT_LT(ms, 5000.0);  // 0.15 s on an idle core; generous for loaded machines and sanitizers
}

// An engine with ground parameters the check refuses fails when it is made, not at its first predict.
TEST(GroundParamsTest, AnEngineWithBadGroundParamsFailsAtConstruction) {
  GroundParams nan_z;
  nan_z.ground_z = NAN;
  const std::string e = test::error_of([&] {
    Engine engine(Model::untrained(2), {.backend = Backend::Cpu, .ground = GroundMode::Auto, .ground_params = nan_z});
  });
  EXPECT_TRUE(contains(e, "ground_z nan m must be finite")) << e;
}

// pose_flow refuses the poses predict refuses, in predict's words (before: 2 I gave finite nonsense, a zero
// pose NaN).
TEST(GroundParamsTest, PoseFlowRefusesPosesThatAreNotRigid) {
  const std::array<float, 16> eye = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  std::array<float, 16> twice{}, zero{}, scaled = eye, turned = eye;
  for (int i = 0; i < 16; ++i) twice[i] = 2 * eye[i];
  scaled[0] = scaled[5] = scaled[10] = 2;
  const float c = std::cos(0.3f), s = std::sin(0.3f);
  turned[0] = c, turned[1] = -s, turned[4] = s, turned[5] = c, turned[3] = 4;
  const std::vector<float> xyz = {1, 2, 3, -4, 5, 0.5f};
  EXPECT_TRUE(contains(test::error_of([&] { pose_flow(xyz, eye, twice); }),
                       "pose_flow: next_pose: pose's bottom row is not 0 0 0 1"));
  EXPECT_TRUE(contains(test::error_of([&] { pose_flow(xyz, zero, eye); }), "pose_flow: pose: pose's bottom row"));
  const std::string e = test::error_of([&] { pose_flow(xyz, scaled, eye); });
  EXPECT_TRUE(contains(e, "pose_flow: pose: pose is not rigid (|R^T R - I| up to 3.000000, det 8.000000")) << e;
  const std::vector<float> f = pose_flow(xyz, eye, turned);  // a rigid pair passes: the flow of its motion
  ASSERT_EQ(f.size(), xyz.size());
  for (float v : f) EXPECT_TRUE(std::isfinite(v));
  for (float v : pose_flow(xyz, turned, turned)) EXPECT_NEAR(v, 0.0f, 1e-5f);
}

class GroundGpuTest : public test::GpuTest {};

TEST_F(GroundGpuTest, MatchesTheCpuBitwiseFromEmptyToLarge) {
  synth::SceneOptions o = synth::SceneOptions::av2();
  o.frames = 1;
  const io::FrameData big = synth::make_scene(o)[0];
  std::vector<float> edges;  // points exactly on bin edges and segment boundaries, and degenerate ones
  ref::GroundParams p;
  const std::vector<float> b = ref::segment_boundaries(p);
  for (uint32_t j = 0; j < p.segments; j += 7)
    for (int k = 1; k < 100; k += 13) {
      const float r = float(k) * p.bin_size;
      edges.insert(edges.end(), {b[2 * j] * r, b[2 * j + 1] * r, -1.7f + 0.01f * float(k % 5)});
    }
  for (int k = 40; k < 80; k += 3)  // on the refinement cells' edges, x = -120 + 2 k exactly
    edges.insert(edges.end(), {-p.max_range + float(k) * p.refine_cell, float(k - 60) * p.refine_cell,
                               -1.7f + 0.05f * float(k % 4)});
  edges.insert(edges.end(), {0, 0, -1.7f, NAN, 1, -1.7f, 1, 2, INFINITY, 500, 0, -1.7f});
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-30, 30);
  std::vector<float> random;
  for (int i = 0; i < 3 * 1000; ++i) random.push_back(i % 3 == 2 ? -1.73f + 0.1f * u(rng) / 30 : u(rng));
  const std::vector<std::pair<const char*, std::vector<float>>> cases = {{"empty", {}},
                                                                         {"one point", {3, 4, -1.7f}},
                                                                         {"edges", edges},
                                                                         {"random", random},
                                                                         {"AV2-scale scene", big.lidar}};
  for (const auto& [name, xyz] : cases) {
    ref::GroundParams q;
    if (xyz.size() == big.lidar.size()) q.ground_z = 0;
    ops::GroundTimes t;
    const std::vector<uint8_t> gpu = ops::segment_ground(ctx(), xyz, q, &t), cpu = ref::segment_ground(xyz, q);
    EXPECT_EQ(gpu, cpu) << name;
    std::printf("%-16s %8zu points: GPU %.2f ms + fits %.2f ms\n", name, xyz.size() / 3, t.gpu_ms, t.fit_ms);
  }
}

// The GPU path checks before it allocates: the same refusal as the CPU's.
TEST_F(GroundGpuTest, RefusesWhatTheCpuRefuses) {
  GroundParams p;
  p.refine_cell = 1e-3f;
  const std::vector<float> xyz = few_points();
  const std::string cpu = test::error_of([&] { segment_ground(xyz, p); });
  EXPECT_EQ(test::error_of([&] { ops::segment_ground(ctx(), xyz, p, nullptr); }), cpu);
  p.refine_cell = 2, p.threshold = NAN;
  EXPECT_TRUE(contains(test::error_of([&] { ops::segment_ground(ctx(), xyz, p, nullptr); }), "threshold nan m"));
}

// GroundMode::Auto in the engine: the mask it reports is the definition's, and the flow is the flow of the
// same frames given that mask.
TEST_F(GroundGpuTest, EngineAutoGroundEqualsGivenMasks) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 2;
  const auto frames = synth::make_scene(o);
  GroundParams gp;
  gp.ground_z = 0;
  std::vector<std::vector<uint8_t>> masks;
  std::vector<FrameView> given, plain;
  for (const auto& f : frames) masks.push_back(ref::segment_ground(f.lidar, gp));
  for (size_t i = 0; i < frames.size(); ++i) {
    given.push_back({frames[i].lidar, frames[i].pose, masks[i], frames[i].timestamp});
    plain.push_back({frames[i].lidar, frames[i].pose, frames[i].ground_mask, frames[i].timestamp});
  }
  for (Backend b : {Backend::Cpu, Backend::Vulkan}) {
    Engine automatic(Model::untrained(2), {.backend = b, .ground = GroundMode::Auto, .ground_params = gp});
    Engine manual(Model::untrained(2), {.backend = b});
    const Prediction a = automatic.predict(plain), m = manual.predict(given);
    EXPECT_EQ(a.ground, masks[0]) << to_string(b);
    EXPECT_EQ(a.flow, m.flow) << to_string(b);
  }
}

}  // namespace
}  // namespace flow4d
