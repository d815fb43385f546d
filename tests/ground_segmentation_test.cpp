// Ground segmentation: the CPU definition on scenes whose ground is known (a plane, generated logs, the
// AV2 sample's map-based mask), and the GPU path against it, bit for bit, from 0 points to an AV2-sized sweep.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "flow4d/engine.h"
#include "host_ref/ground_segmentation.h"
#include "formats/h5log.h"
#include "ops/ground_segmentation.h"
#include "synth/lidar_scene.h"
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
