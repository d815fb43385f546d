// Metrics against hand-computed values (docs/metrics.md), on the real AV2 sample, the generator's
// invariants, and pictures read back.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "eval/evaluate_log.h"
#include "eval/metrics.h"
#include "eval/render.h"
#include "flow4d/error.h"
#include "formats/h5log.h"
#include "formats/png.h"
#include "synth/lidar_scene.h"

namespace flow4d {
namespace {

namespace fs = std::filesystem;
const std::string kAv2 = std::string(FLOW4D_SHARED_DIR) + "/data/av2_sample/7fab2350-7eaf-3b7e-a39d-6937a4c1bede.h5";

// A hand-built frame: each point with its position, prediction, truth, category; pose flow zero.
struct Frame {
  std::vector<float> points, pred, gt, pose;
  std::vector<uint8_t> valid, category, mask;
  void add(float x, float y, std::array<float, 3> p, std::array<float, 3> g, uint8_t cat, bool ok = true,
           bool in_mask = true) {
    points.insert(points.end(), {x, y, 0.5f});
    pred.insert(pred.end(), p.begin(), p.end());
    gt.insert(gt.end(), g.begin(), g.end());
    pose.insert(pose.end(), {0, 0, 0});
    valid.push_back(ok);
    category.push_back(cat);
    mask.push_back(in_mask);
  }
  eval::FrameInput input() const { return {points, pred, gt, pose, valid, category, mask}; }
};

TEST(MetricsTest, ThreeWayByHand) {
  Frame f;
  f.add(1, 0, {1.1f, 0, 0}, {1, 0, 0}, 19);       // foreground dynamic, EPE 0.1, predicted dynamic (TP)
  f.add(2, 0, {0.3f, 0, 0}, {0.6f, 0, 0}, 19);    // foreground dynamic, EPE 0.3, predicted dynamic (TP)
  f.add(3, 0, {0.01f, 0, 0}, {0, 0, 0}, 0);       // background static, EPE 0.01
  f.add(4, 0, {0.07f, 0, 0}, {0.04f, 0, 0}, 0);   // background static (0.04 < 0.05), EPE 0.03, predicted dynamic (FP)
  f.add(5, 0, {0, 0, 0}, {0, 0.03f, 0}, 17);      // foreground static, EPE 0.03
  f.add(6, 0, {0, 0, 0}, {0.2f, 0, 0}, 4);        // foreground dynamic, EPE 0.2, missed (FN)
  f.add(40, 0, {NAN, 9, 9}, {0, 0, 0}, 0);        // beyond 35 m: excluded (its NaN prediction with it)
  f.add(8, 0, {NAN, 5, 5}, {0, 0, 0}, 0, false);  // invalid ground truth: excluded
  f.add(9, 0, {5, 5, INFINITY}, {0, 0, 0}, 0, true, false);  // outside the mask (ground): excluded
  const eval::ThreeWay t = eval::three_way_frame(f.input());
  EXPECT_EQ(t.n_fd, 3u);
  EXPECT_EQ(t.n_bs, 2u);
  EXPECT_EQ(t.n_fs, 1u);
  EXPECT_NEAR(t.fd, (0.1 + 0.3 + 0.2) / 3, 1e-6);
  EXPECT_NEAR(t.bs, (0.01 + 0.03) / 2, 1e-6);
  EXPECT_NEAR(t.fs, 0.03, 1e-6);
  EXPECT_NEAR(t.three_way(), (0.2 + 0.02 + 0.03) / 3, 1e-6);
  EXPECT_EQ(t.tp, 2u);
  EXPECT_EQ(t.fp, 1u);
  EXPECT_EQ(t.fn, 1u);
  EXPECT_NEAR(t.iou, 2.0 / (4 + 1e-6), 1e-9);
}

// A non-finite prediction at an evaluated point is an error: dropping it would score it as perfect (an
// all-NaN prediction would win every metric).
TEST(MetricsTest, NonFinitePredictionsAreRefused) {
  Frame f;
  f.add(1, 0, {1.1f, 0, 0}, {1, 0, 0}, 19);
  f.add(7, 0, {NAN, 0, 0}, {1, 0, 0}, 19);
  f.add(8, 0, {0, INFINITY, 0}, {0, 0, 0}, 0);
  try {
    eval::three_way_frame(f.input());
    FAIL() << "a NaN prediction must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("non-finite flow at 2 evaluated point(s)"), std::string::npos) << e.what();
  }
  EXPECT_THROW(eval::bucketed_frame(f.input()), Error);
}

TEST(MetricsTest, EmptySubsetsAndFrameMeanVersusCountWeighted) {
  Frame a, b, c;
  a.add(1, 0, {1, 0, 0}, {2, 0, 0}, 19);                                     // one FD point, EPE 1
  for (int i = 0; i < 3; ++i) b.add(1.0f + i, 0, {1, 0, 0}, {1, 0, 0}, 19);  // three FD points, EPE 0
  c.add(1, 0, {0, 0, 0}, {0, 0, 0}, 0);                                      // no foreground at all
  const eval::ThreeWay tc = eval::three_way_frame(c.input());
  EXPECT_EQ(tc.fd, 0.0) << "an empty subset contributes 0.0";
  EXPECT_EQ(tc.n_fd, 0u);
  eval::Report r;
  for (const Frame* f : {&a, &b, &c}) r.add(eval::three_way_frame(f->input()), eval::bucketed_frame(f->input()));
  r.finish();
  EXPECT_NEAR(r.frame_mean.fd, (1.0 + 0.0 + 0.0) / 3, 1e-9) << "the OpenSceneFlow quirk: the empty frame counts 0";
  EXPECT_NEAR(r.count_weighted.fd, 1.0 / 4, 1e-9);
  EXPECT_EQ(r.frames, 3u);
  const std::string json = r.json();
  EXPECT_NE(json.find("\"count_weighted\""), std::string::npos);
  EXPECT_NE(r.table().find("Three-way"), std::string::npos);
}

TEST(MetricsTest, BucketEdgesAndMetaClasses) {
  EXPECT_EQ(eval::speed_bucket(0.0), 0);
  EXPECT_EQ(eval::speed_bucket(0.0399), 0);
  EXPECT_EQ(eval::speed_bucket(0.04), 1);
  EXPECT_EQ(eval::speed_bucket(0.079), 1);
  EXPECT_EQ(eval::speed_bucket(1.99), 49);
  EXPECT_EQ(eval::speed_bucket(2.0), 50);
  EXPECT_EQ(eval::speed_bucket(30.0), 50);
  EXPECT_EQ(eval::meta_class_of(0), eval::kBackground);
  EXPECT_EQ(eval::meta_class_of(19), eval::kCar);
  EXPECT_EQ(eval::meta_class_of(6), eval::kOtherVehicles);  // BOX_TRUCK
  EXPECT_EQ(eval::meta_class_of(23), eval::kPedestrian);    // STROLLER
  EXPECT_EQ(eval::meta_class_of(30), eval::kWheeledVru);    // WHEELED_RIDER
  for (uint8_t not_scored : {1, 5, 8, 9, 10, 12, 13, 21, 22, 24})
    EXPECT_EQ(eval::meta_class_of(not_scored), -1) << int(not_scored);
}

TEST(MetricsTest, BucketedNormalizedByHand) {
  Frame f;
  f.add(1, 0, {0.6f, 0, 0}, {0.5f, 0, 0}, 19);     // CAR, speed 0.5 (bucket 12), EPE 0.1 -> normalized 0.2
  f.add(2, 0, {0.5f, 0.3f, 0}, {0.5f, 0, 0}, 19);  // same bucket, EPE 0.3: bucket mean EPE 0.2 / speed 0.5 = 0.4
  f.add(3, 0, {0.02f, 0, 0}, {0, 0, 0}, 19);       // CAR static, EPE 0.02
  f.add(4, 0, {0.1f, 0, 0}, {1.0f, 0, 0}, 0);      // BACKGROUND moving in truth: still the static bucket, EPE 0.9
  f.add(5, 0, {0, 0, 0}, {1.0f, 0, 0}, 5);         // BOLLARD: not evaluated
  const eval::Bucketed b = eval::bucketed_frame(f.input());
  EXPECT_EQ(b.cells[eval::kCar][12].count, 2u);
  EXPECT_EQ(b.cells[eval::kBackground][0].count, 1u);
  const eval::BucketedSummary s = eval::summarize(b);
  EXPECT_NEAR(s.dynamic_epe[eval::kCar], 0.2 / 0.5, 1e-6);
  EXPECT_NEAR(s.static_epe[eval::kCar], 0.02, 1e-6);
  EXPECT_NEAR(s.static_epe[eval::kBackground], 0.9, 1e-6);
  EXPECT_TRUE(std::isnan(s.dynamic_epe[eval::kBackground]));
  EXPECT_TRUE(std::isnan(s.static_epe[eval::kPedestrian]));
  EXPECT_NEAR(s.mean_static, (0.9 + 0.02) / 2, 1e-6) << "NaN-skipping mean over classes";
  EXPECT_NEAR(s.mean_dynamic, 0.4, 1e-6);
}

TEST(MetricsTest, DirectionsByHand) {
  Frame f;
  f.add(1, 0, {0.5f, 0, 0}, {1.0f, 0, 0}, 19);         // CAR: half the length, same way (ratio 0.5, cosine 1)
  f.add(2, 0, {0, 0.4f, 0}, {0.2f, 0, 0}, 19);         // CAR: across (ratio 2, cosine 0)
  f.add(3, 0, {-0.3f, 0, 0}, {0.3f, 0, 0}, 19);        // CAR: backwards (ratio 1, cosine -1)
  f.add(4, 0, {0.9f, 0, 0}, {0.04f, 0, 0}, 19);        // CAR moving under 0.05 m: not counted
  f.add(5, 0, {0, 0.005f, 0}, {0.1f, 0, 0}, 17);       // PEDESTRIAN: 5 mm across is not "across" (under 1 cm)
  f.add(6, 0, {0, 0, 0}, {0.1f, 0, 0}, 17);            // PEDESTRIAN: nothing predicted (ratio 0, cosine 0)
  f.add(7, 0, {0.2f, 0, 0}, {0.2f, 0, 0}, 0);          // BACKGROUND: never counted
  f.add(8, 0, {0, 1, 0}, {1, 0, 0}, 19, false);        // invalid ground truth: not counted
  f.add(9, 0, {0, 1, 0}, {1, 0, 0}, 19, true, false);  // outside the mask: not counted
  eval::Directions d = eval::directions_frame(f.input());
  const eval::DirectionCell& car = d.cells[eval::kCar];
  EXPECT_EQ(car.count, 3u);
  EXPECT_NEAR(car.length_ratio_sum, 0.5 + 2 + 1, 1e-6);
  EXPECT_NEAR(car.cosine_sum, 1 + 0 - 1, 1e-6);
  EXPECT_EQ(car.across, 1u);
  const eval::DirectionCell& walker = d.cells[eval::kPedestrian];
  EXPECT_EQ(walker.count, 2u);
  EXPECT_NEAR(walker.length_ratio_sum, 0.05, 1e-6);
  EXPECT_NEAR(walker.cosine_sum, 0, 1e-6);
  EXPECT_EQ(walker.across, 0u);
  EXPECT_EQ(d.cells[eval::kBackground].count, 0u);
  d.add(d);
  EXPECT_EQ(d.cells[eval::kCar].count, 6u);
  eval::Report r;
  r.add(eval::three_way_frame(f.input()), eval::bucketed_frame(f.input()), eval::directions_frame(f.input()));
  r.finish();
  const std::string table = r.directions_table();
  EXPECT_NE(table.find("CAR"), std::string::npos) << table;
  EXPECT_NE(r.json().find("\"length_ratio\""), std::string::npos);
}

TEST(MetricsTest, MismatchedInputIsRefused) {
  Frame f;
  f.add(1, 0, {0, 0, 0}, {0, 0, 0}, 0);
  f.pred.push_back(0);
  EXPECT_THROW(eval::three_way_frame(f.input()), Error);
}

// On the real sample: truth as the prediction is perfect; ego motion alone leaves the movers' error.
TEST(MetricsTest, Av2Sample) {
  if (!fs::exists(kAv2)) GTEST_SKIP() << "optional data absent: " << kAv2;
  io::LogReader log(kAv2);
  const io::FrameData f = log.read(0, true), next = log.read(1);
  const std::vector<float> pf = eval::pose_flow(f, next);
  std::vector<uint8_t> mask(f.points());
  for (size_t i = 0; i < mask.size(); ++i) mask[i] = !f.ground_mask[i];
  const eval::FrameInput perfect{f.lidar, f.flow, f.flow, pf, f.flow_is_valid, f.flow_category_indices, mask};
  const eval::ThreeWay t = eval::three_way_frame(perfect);
  EXPECT_EQ(t.fd, 0.0);
  EXPECT_EQ(t.bs, 0.0);
  EXPECT_EQ(t.fs, 0.0);
  EXPECT_NEAR(t.iou, 1.0, 1e-6);
  EXPECT_GT(t.n_fd, 1000u);
  const eval::BucketedSummary sp = eval::summarize(eval::bucketed_frame(perfect));
  EXPECT_EQ(sp.mean_dynamic, 0.0);

  const eval::FrameInput pose{f.lidar, pf, f.flow, pf, f.flow_is_valid, f.flow_category_indices, mask};
  const eval::ThreeWay b = eval::three_way_frame(pose);
  EXPECT_TRUE(std::isfinite(b.fd));
  EXPECT_GT(b.fd, 0.1) << "moving objects are missed by ego motion alone";
  EXPECT_LT(b.bs, 0.01) << "the static world is explained by ego motion";
  EXPECT_EQ(b.tp, 0u);
  const eval::BucketedSummary sb = eval::summarize(eval::bucketed_frame(pose));
  EXPECT_NEAR(sb.mean_dynamic, 1.0, 1e-9) << "zero relative flow: normalized EPE is exactly 1";
}

// Several logs scored as one split: frame means over all their frames, so two logs weigh by their frames;
// a zero-flow prediction scores differently from the truth, and unpaired lists are refused.
TEST(MetricsTest, LogsScoredAsOneSplit) {
  const fs::path dir = fs::temp_directory_path() / "flow4d_eval_split";
  fs::create_directories(dir);
  std::vector<std::string> logs, preds;
  for (int k = 0; k < 2; ++k) {
    synth::SceneOptions o = synth::SceneOptions::tiny();
    o.frames = 2 + k;  // 1 and 2 frames with a successor
    o.seed = uint32_t(7 + k);
    const auto frames = synth::make_scene(o);
    logs.push_back((dir / ("log" + std::to_string(k) + ".h5")).string());
    synth::write_log(logs.back(), frames, true);
    preds.push_back((dir / ("pred" + std::to_string(k) + ".h5")).string());
    io::FlowWriter w(preds.back(), true, io::Inputs{logs.back()});
    for (size_t i = 0; i + 1 < frames.size(); ++i)  // the truth, except zero flow in log 1: differs from log 0
      w.write(frames[i].timestamp, k == 0 ? frames[i].flow : std::vector<float>(frames[i].flow.size(), 0.0f),
              std::vector<uint8_t>(frames[i].points(), 0));
    w.commit();
  }
  const eval::Report a = eval::evaluate(preds[0], logs[0]), b = eval::evaluate(preds[1], logs[1]);
  const eval::Report both = eval::evaluate_logs(preds, logs);
  ASSERT_EQ(a.frames, 1u);
  ASSERT_EQ(b.frames, 2u);
  EXPECT_EQ(both.frames, 3u);
  EXPECT_EQ(a.frame_mean.bs, 0.0);
  EXPECT_GT(b.frame_mean.bs, 0.1) << "zero flow misses the ego motion";
  EXPECT_NEAR(both.frame_mean.bs, (a.frame_mean.bs + 2 * b.frame_mean.bs) / 3, 1e-12);
  EXPECT_NEAR(both.frame_mean.fd, (a.frame_mean.fd + 2 * b.frame_mean.fd) / 3, 1e-12);
  EXPECT_EQ(both.count_weighted.n_bs, a.count_weighted.n_bs + b.count_weighted.n_bs);
  EXPECT_THROW(eval::evaluate_logs({preds[0]}, logs), Error);
  EXPECT_THROW(eval::evaluate_logs({}, {}), Error);
  EXPECT_THROW(eval::evaluate_logs({preds[1], preds[0]}, logs), Error) << "a prediction of another log's frames";
  fs::remove_all(dir);
}

// The generator: static points move with the ego only, objects rigidly, same seed same bytes.
TEST(SynthTest, Invariants) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 3;
  o.seed = 12;
  const auto frames = synth::make_scene(o);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_TRUE(frames.back().flow.empty()) << "the last frame has no ground truth";
  size_t moving_objects = 0;
  for (size_t fi = 0; fi + 1 < frames.size(); ++fi) {
    const io::FrameData& f = frames[fi];
    EXPECT_GT(f.points(), 2000u);
    EXPECT_LT(f.points(), 20000u);
    ASSERT_EQ(f.flow.size(), f.lidar.size());
    const std::vector<float> pf = eval::pose_flow(f, frames[fi + 1]);
    std::map<int32_t, std::array<double, 3>> object_motion;
    for (size_t i = 0; i < f.points(); ++i) {
      const double r = std::hypot(f.lidar[3 * i], f.lidar[3 * i + 1]);
      ASSERT_LE(r, o.max_range + 1.0);
      double rel[3];
      for (int a = 0; a < 3; ++a) rel[a] = double(f.flow[3 * i + a]) - pf[3 * i + a];
      const double speed = std::sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]);
      const int32_t id = f.instance[i];
      if (f.flow_category_indices[i] == 0) {
        ASSERT_LT(speed, 2e-3) << "static point " << i << " moves on its own";
      }
      if (id == 0) continue;
      auto [it, fresh] = object_motion.emplace(id, std::array<double, 3>{rel[0], rel[1], rel[2]});
      if (!fresh) {
        for (int a = 0; a < 3; ++a) {
          ASSERT_NEAR(rel[a], it->second[a], 2e-3) << "object " << id << " is not rigid";
        }
      }
    }
    for (const auto& [id, m] : object_motion) moving_objects += std::hypot(m[0], m[1]) > 0.05;
  }
  EXPECT_GT(moving_objects, 2u) << "the scene should have movers";

  const fs::path dir = fs::temp_directory_path() / ("flow4d_synth_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  synth::write_log((dir / "a.h5").string(), frames, true);
  synth::write_log((dir / "b.h5").string(), synth::make_scene(o), true);
  std::ifstream fa(dir / "a.h5", std::ios::binary), fb(dir / "b.h5", std::ios::binary);
  const std::string ba((std::istreambuf_iterator<char>(fa)), {}), bb((std::istreambuf_iterator<char>(fb)), {});
  EXPECT_EQ(ba, bb) << "the same seed must give the same file";
  EXPECT_THROW(synth::write_log((dir / "a.h5").string(), frames, false), Error) << "existing files are kept";
  o.seed = 13;
  EXPECT_NE(synth::make_scene(o)[0].lidar, frames[0].lidar);
  io::LogReader back((dir / "a.h5").string());
  EXPECT_EQ(back.read(0, true).instance, frames[0].instance);
  fs::remove_all(dir);
}

TEST(SynthTest, Av2ScaleHasAboutAHundredThousandPoints) {
  synth::SceneOptions o = synth::SceneOptions::av2();
  o.frames = 1;
  const auto f = synth::make_scene(o)[0];
  EXPECT_GT(f.points(), 80000u);
  EXPECT_LT(f.points(), 130000u);
  for (size_t i = 0; i < f.points(); ++i) ASSERT_LE(std::hypot(f.lidar[3 * i], f.lidar[3 * i + 1]), 51.2 + 0.5);
}

TEST(RenderTest, PngAndPlyReadBack) {
  const fs::path dir = fs::temp_directory_path() / ("flow4d_render_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Three points: static, moving forward (+x) at full colour, and one hidden by the mask.
  const std::vector<float> points = {10, 0, 0, 0, 10, 0, -10, -10, 0};
  const std::vector<float> pose = {0.1f, 0, 0, 0.1f, 0, 0, 0.1f, 0, 0};
  const std::vector<float> pred = {0.1f, 0, 0, 1.1f, 0, 0, 0.1f, 0, 0};
  const std::vector<float> gt = {0.1f, 0, 0, 0.1f, 0, 0, 0.1f, 0, 0};
  const std::vector<uint8_t> mask = {1, 1, 0};
  eval::BevOptions o;
  o.pixels = 200;
  o.range = 20;
  const std::string png = (dir / "bev.png").string();
  io::write_png(png, eval::render_bev(points, pred, gt, pose, mask, o), io::Existing::replace);
  const io::Image img = io::read_png(png);
  EXPECT_EQ(img.width, 3 * 200 + 4);
  EXPECT_EQ(img.height, 200);
  auto pixel = [&](int panel, float x, float y) {
    const auto [c, r] = eval::bev_pixel(x, y, o);
    const uint8_t* p = img.at(panel * 202 + c, r);
    return std::array<uint8_t, 3>{p[0], p[1], p[2]};
  };
  const std::array<uint8_t, 3> white{255, 255, 255}, black{0, 0, 0};
  EXPECT_EQ(pixel(0, 10, 0), white) << "static in truth";
  EXPECT_EQ(pixel(1, 10, 0), white) << "static in the prediction";
  EXPECT_EQ(pixel(1, 0, 10), eval::flow_color(1, 0, 1)) << "moving forward at full colour";
  EXPECT_NE(eval::flow_color(1, 0, 1), white);
  EXPECT_EQ(pixel(2, 0, 10), eval::error_color(1.0, 0.5)) << "error of 1 m is saturated";
  EXPECT_EQ(pixel(1, -10, -10), black) << "masked points are not drawn";
  EXPECT_EQ(pixel(1, 5, 5), black) << "background";
  // The wheel: opposite motions get different hues, zero is white, saturation grows with magnitude.
  EXPECT_EQ(eval::flow_color(0, 0, 1), white);
  EXPECT_NE(eval::flow_color(1, 0, 1), eval::flow_color(-1, 0, 1));
  const auto half = eval::flow_color(0.5, 0, 1), full = eval::flow_color(1, 0, 1);
  EXPECT_GT(int(half[0]) + half[1] + half[2], int(full[0]) + full[1] + full[2]);

  const std::string ply = (dir / "cloud.ply").string();
  eval::write_ply(ply, points, pred, pose, 1.0f, io::Existing::replace);
  std::ifstream f(ply);
  std::string line, last;
  int header = 0;
  bool count = false;
  while (std::getline(f, line)) {
    if (line == "element vertex 3") count = true;
    if (line == "end_header")
      header = 1;
    else if (header)
      ++header, last = line;
  }
  EXPECT_TRUE(count);
  EXPECT_EQ(header, 4) << "three vertex lines";
  EXPECT_EQ(last, "-10 -10 0 255 255 255");
  EXPECT_THROW(io::read_png((dir / "missing.png").string()), Error);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace flow4d

namespace flow4d {
namespace {

// A picture that reads without the README: titles, the colour wheel, a scale bar, the ego vehicle.
TEST(RenderTest, PanelsCarryTitlesLegendScaleAndEgo) {
  const std::vector<float> pts = {10, 0, 0}, zero = {0, 0, 0};
  eval::BevOptions o;
  const io::Image img = eval::render_bev(pts, zero, zero, zero, {}, o);
  ASSERT_EQ(img.width, 3 * o.pixels + 4);
  auto white = [&](int x, int y) {
    const uint8_t* p = img.at(x, y);
    return p[0] == 255 && p[1] == 255 && p[2] == 255;
  };
  auto lit_in = [&](int x0, int y0, int x1, int y1) {
    int n = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) n += white(x, y);
    return n;
  };
  for (int panel = 0; panel < 3; ++panel) {
    const int x0 = panel * (o.pixels + 2);
    EXPECT_GT(lit_in(x0, 0, x0 + 200, 24), 40) << "title of panel " << panel;
    EXPECT_GT(lit_in(x0, o.pixels - 20, x0 + 120, o.pixels), 60) << "scale bar of panel " << panel;
  }
  const auto front = eval::bev_pixel(3.8f, 0.0f, o);
  EXPECT_TRUE(white(front[0], front[1])) << "the ego vehicle's front edge";
  // The wheel: forward motion (up in the picture) at the rim has the colour flow_color gives it.
  const int r = std::max(8, o.pixels / 14), cx = o.pixels - r - 12, cy = o.pixels - r - 32;
  const auto want = eval::flow_color(o.max_flow * (r - 1.0) / r, 0, o.max_flow);
  const uint8_t* rim = img.at(cx, cy - (r - 1));
  EXPECT_EQ(std::vector<uint8_t>(rim, rim + 3), std::vector<uint8_t>(want.begin(), want.end()));
}

}  // namespace
}  // namespace flow4d
