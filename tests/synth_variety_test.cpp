// `flow4d synth --variety` (synth/movers.h): the ground-truth flow against an independent recomputation,
// speeds from walking to highway, the same seed the same bytes, and the scene without the switch unchanged.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "eval/evaluate_log.h"
#include "formats/h5log.h"
#include "synth/lidar_scene.h"
#include "synth/movers.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

namespace fs = std::filesystem;
constexpr double kDt = 0.1;

// A mover's pose at time t by Simpson's rule over its motion model (speed linear in t, heading linear in
// t), not by the generator's closed form.
synth::Pose2 integrate(const synth::Mover& m, double t) {
  const int n = 2000;
  const double h = (t - m.t_ref) / n;
  double x = 0, y = 0;
  for (int i = 0; i <= n; ++i) {
    const double tau = m.t_ref + i * h, speed = m.speed0 + m.accel * tau;
    const double heading = m.ref.heading + m.yaw_rate * (tau - m.t_ref), weight = i == 0 || i == n ? 1 : i % 2 ? 4 : 2;
    x += weight * speed * std::cos(heading);
    y += weight * speed * std::sin(heading);
  }
  return {m.ref.x + x * h / 3, m.ref.y + y * h / 3, m.ref.heading + m.yaw_rate * (t - m.t_ref)};
}

// p (ego frame of `pose`) into the world, and back.
std::array<double, 3> to_world(const std::array<float, 16>& pose, const double p[3]) {
  std::array<double, 3> w{};
  for (int r = 0; r < 3; ++r)
    w[r] = pose[r * 4] * p[0] + pose[r * 4 + 1] * p[1] + pose[r * 4 + 2] * p[2] + pose[r * 4 + 3];
  return w;
}
std::array<double, 3> to_ego(const std::array<float, 16>& pose, const std::array<double, 3>& w) {
  std::array<double, 3> p{};
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) p[c] += pose[r * 4 + c] * (w[r] - pose[r * 4 + 3]);
  return p;
}

synth::SceneOptions varied(uint32_t seed, int frames) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.variety = true;
  o.seed = seed;
  o.frames = frames;
  return o;
}

struct Checked {
  size_t moving = 0, turning = 0, changing_speed = 0, parked = 0, still = 0;
};

// One frame: every point on a body against the body's rigid motion over 0.1 s, every other point against
// the pose flow; the instance id names the body the point lies on.
void check_frame(const synth::VarietyWorld& w, const io::FrameData& f, const io::FrameData& next, double t,
                 Checked& n) {
  const std::vector<float> pf = eval::pose_flow(f, next);
  ASSERT_EQ(f.flow.size(), f.lidar.size());
  for (size_t i = 0; i < f.points(); ++i) {
    const float* fl = &f.flow[3 * i];
    const int32_t id = f.instance[i];
    ASSERT_EQ(f.flow_is_valid[i], 1);
    ASSERT_EQ(id == 0, f.flow_category_indices[i] == 0) << "point " << i;
    if (f.ground_mask[i]) {
      ASSERT_EQ(id, 0) << "ground point " << i;
    }
    if (id == 0) {
      for (int a = 0; a < 3; ++a) ASSERT_NEAR(fl[a], pf[3 * i + a], 1e-4) << "static point " << i << " at t " << t;
      ++n.still;
      continue;
    }
    ASSERT_LE(size_t(id), w.bodies.size());
    const synth::Mover& m = w.bodies[size_t(id) - 1];
    ASSERT_EQ(m.category, f.flow_category_indices[i]);
    const double p[3] = {f.lidar[3 * i], f.lidar[3 * i + 1], f.lidar[3 * i + 2]};
    const std::array<double, 3> wp = to_world(f.pose, p);
    const synth::Pose2 a = integrate(m, t), b = integrate(m, t + kDt);
    const double c = std::cos(a.heading), s = std::sin(a.heading);
    const double u = c * (wp[0] - a.x) + s * (wp[1] - a.y), v = -s * (wp[0] - a.x) + c * (wp[1] - a.y);
    ASSERT_LE(std::abs(u), m.len / 2 + 0.15) << "point " << i << " is not on body " << id;  // range noise: 2 cm
    ASSERT_LE(std::abs(v), m.wid / 2 + 0.15) << "point " << i << " is not on body " << id;
    ASSERT_LE(wp[2], m.hgt + 0.15);
    const std::array<double, 3> moved = {b.x + std::cos(b.heading) * u - std::sin(b.heading) * v,
                                         b.y + std::sin(b.heading) * u + std::cos(b.heading) * v, wp[2]};
    const std::array<double, 3> q = to_ego(next.pose, moved);
    for (int k = 0; k < 3; ++k)
      ASSERT_NEAR(fl[k], q[k] - p[k], 1e-4) << "point " << i << " on body " << id << " at t " << t;
    const bool still = m.speed0 == 0 && m.accel == 0 && m.yaw_rate == 0;
    if (still) {  // parked: the pose flow as well
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(fl[k], pf[3 * i + k], 1e-4);
    }
    n.parked += still;
    n.moving += !still;
    n.turning += m.yaw_rate != 0;
    n.changing_speed += m.accel != 0;
  }
}

// Every frame with a successor through check_frame; the log must show a moving body.
void check_log(const synth::VarietyWorld& w, const std::vector<io::FrameData>& frames, uint32_t seed) {
  Checked n;
  for (size_t f = 0; f + 1 < frames.size(); ++f)
    ASSERT_NO_FATAL_FAILURE(check_frame(w, frames[f], frames[f + 1], double(f) * kDt, n))
        << "seed " << seed << " frame " << f;
  EXPECT_GT(n.moving, 0u) << "seed " << seed;
}

TEST(SynthVarietyTest, GroundTruthFlowIsExact) {
  Checked n;
  for (uint32_t seed : {3u, 11u, 42u, 77u}) {
    const synth::SceneOptions o = varied(seed, 6);
    const synth::VarietyWorld w = synth::variety_world(o);
    const auto frames = synth::make_scene(o);
    ASSERT_EQ(frames.size(), 6u);
    EXPECT_TRUE(frames.back().flow.empty()) << "the last frame has no ground truth";
    for (size_t f = 0; f + 1 < frames.size(); ++f) {
      ASSERT_NO_FATAL_FAILURE(check_frame(w, frames[f], frames[f + 1], double(f) * kDt, n))
          << "seed " << seed << " frame " << f;
    }
  }
  std::printf("checked %zu static points, %zu on parked cars, %zu on movers (%zu turning, %zu changing speed)\n",
              n.still, n.parked, n.moving, n.turning, n.changing_speed);
  EXPECT_GT(n.moving, 500u);
  EXPECT_GT(n.turning, 50u);
  EXPECT_GT(n.changing_speed, 50u);
  EXPECT_GT(n.parked, 100u);
}

TEST(SynthVarietyTest, SensorNoiseAndDropout) {
  const synth::SceneOptions o = varied(5, 2);
  const synth::VarietyWorld w = synth::variety_world(o);
  EXPECT_EQ(w.range_sigma, 0.02);
  EXPECT_GT(w.dropout, 0.0);
  EXPECT_LT(w.dropout, 0.05);
  const io::FrameData f = synth::make_scene(o)[0];
  double sum = 0, sum2 = 0;
  size_t ground = 0;
  for (size_t i = 0; i < f.points(); ++i) {
    if (!f.ground_mask[i]) continue;
    const double z = f.lidar[3 * i + 2];
    sum += z, sum2 += z * z, ++ground;
  }
  ASSERT_GT(ground, 1000u);
  const double sd = std::sqrt(sum2 / double(ground) - (sum / double(ground)) * (sum / double(ground)));
  EXPECT_GT(sd, 0.002) << "range noise moves ground returns off the plane";
  EXPECT_LT(sd, 0.02);
  EXPECT_LT(f.points(), size_t(o.beams) * size_t(o.azimuth_steps));
}

// Over 20 seeds: the ego from standing still to fast, movers from walking pace to highway speed.
TEST(SynthVarietyTest, SpeedsSpanWalkingToHighway) {
  double fastest = 0, ego_min = 1e9, ego_max = 0, cyclist_min = 1e9, cyclist_max = 0;
  size_t walking = 0, turning = 0, braking = 0, accelerating = 0, crossing = 0, oncoming = 0;
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const synth::SceneOptions o = varied(seed, 2);
    for (const synth::Mover& m : synth::variety_world(o).bodies) {
      turning += m.yaw_rate != 0;
      braking += m.accel < 0;
      accelerating += m.accel > 0;
      crossing += m.category == 19 && std::abs(std::abs(m.ref.heading) - M_PI / 2) < 1e-9;
      oncoming += m.speed0 > 0 && m.ref.heading == M_PI;
    }
    const auto frames = synth::make_scene(o);
    const io::FrameData& f = frames[0];
    const double ego = std::hypot(frames[1].pose[3] - f.pose[3], frames[1].pose[7] - f.pose[7]) / kDt;
    ego_min = std::min(ego_min, ego), ego_max = std::max(ego_max, ego);
    const std::vector<float> pf = eval::pose_flow(f, frames[1]);
    for (size_t i = 0; i < f.points(); ++i) {
      const double speed =
          std::hypot(f.flow[3 * i] - pf[3 * i], f.flow[3 * i + 1] - pf[3 * i + 1], f.flow[3 * i + 2] - pf[3 * i + 2]) /
          kDt;
      fastest = std::max(fastest, speed);
      if (f.flow_category_indices[i] == 17) {
        EXPECT_LT(speed, 2.4) << "pedestrians walk (2 m/s, turning adds at most 0.3 m/s at the box's corners)";
        walking += speed > 0.4 && speed < 2.0;
      }
      if (f.flow_category_indices[i] == 4)
        cyclist_min = std::min(cyclist_min, speed), cyclist_max = std::max(cyclist_max, speed);
    }
  }
  std::printf("ego %.2f-%.2f m/s, fastest point %.1f m/s, cyclists %.1f-%.1f m/s, %zu walking points\n", ego_min,
              ego_max, fastest, cyclist_min, cyclist_max, walking);
  std::printf("movers: %zu turning, %zu braking, %zu accelerating, %zu crossing cars, %zu oncoming\n", turning, braking,
              accelerating, crossing, oncoming);
  EXPECT_LT(ego_min, 1e-3) << "some ego vehicles stand still";
  EXPECT_GT(ego_max, 15.0);
  EXPECT_GT(fastest, 20.0) << "highway speeds";
  EXPECT_GT(walking, 50u) << "pedestrians below 2 m/s";
  EXPECT_GT(cyclist_min, 2.5);
  EXPECT_LT(cyclist_max, 8.6);
  EXPECT_GT(turning, 5u);
  EXPECT_GT(braking, 5u);
  EXPECT_GT(accelerating, 5u);
  EXPECT_GT(crossing, 3u);
  EXPECT_GT(oncoming, 10u);
}

// More pedestrians, the rest of the traffic as the seed draws it: the bodies drawn before the walkers are
// the same, and the walkers are the scale times as many (rounded as the count is).
TEST(SynthVarietyTest, PedestrianScaleAddsWalkers) {
  size_t walkers_1 = 0, walkers_3 = 0, points_1 = 0, points_3 = 0;
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    synth::SceneOptions o = varied(seed, 2);
    const synth::VarietyWorld a = synth::variety_world(o);
    o.pedestrian_scale = 1.0;
    EXPECT_EQ(synth::make_scene(o)[0].lidar, synth::make_scene(varied(seed, 2))[0].lidar) << "scale 1 is the old scene";
    o.pedestrian_scale = 3.0;
    const synth::VarietyWorld b = synth::variety_world(o);
    size_t first_a = 0, first_b = 0, wa = 0, wb = 0;
    while (first_a < a.bodies.size() && a.bodies[first_a].category != 17) ++first_a;
    while (first_b < b.bodies.size() && b.bodies[first_b].category != 17) ++first_b;
    ASSERT_EQ(first_a, first_b) << "seed " << seed << ": the traffic before the walkers changed";
    for (size_t i = 0; i < first_a; ++i) {
      EXPECT_EQ(a.bodies[i].ref.x, b.bodies[i].ref.x);
      EXPECT_EQ(a.bodies[i].speed0, b.bodies[i].speed0);
    }
    for (const auto& m : a.bodies) wa += m.category == 17;
    for (const auto& m : b.bodies) wb += m.category == 17;
    EXPECT_EQ(wb, size_t(int(double(wa) * 3.0 + 0.5))) << "seed " << seed;
    walkers_1 += wa, walkers_3 += wb;
    const auto one = synth::make_scene(varied(seed, 2)), three = synth::make_scene(o);
    for (uint8_t c : one[0].flow_category_indices) points_1 += c == 17;
    for (uint8_t c : three[0].flow_category_indices) points_3 += c == 17;
  }
  std::printf("walkers %zu -> %zu, their points %zu -> %zu\n", walkers_1, walkers_3, points_1, points_3);
  EXPECT_GT(points_3, 2 * points_1) << "three times the walkers, well over twice their points";
}

// Lane traffic (cars and trucks heading along the road, not parked, within the lanes): whether those at
// y > 0 drive towards -x (right-hand traffic) or towards +x.
struct Lanes {
  int keeps_right = 0, keeps_left = 0;
};
Lanes lane_traffic(const synth::VarietyWorld& w) {
  Lanes l;
  for (const synth::Mover& m : w.bodies) {
    if ((m.category != 19 && m.category != 6) || m.speed0 + std::abs(m.accel) == 0 || std::abs(m.ref.y) > 5) continue;
    if (std::abs(std::sin(m.ref.heading)) > 0.5) continue;  // crossing at a side street
    const bool towards_minus_x = std::cos(m.ref.heading) < 0;
    (towards_minus_x == (m.ref.y > 0) ? l.keeps_right : l.keeps_left)++;
  }
  return l;
}

TEST(SynthVarietyTest, EitherSideHidesWhichSideTrafficKeepsTo) {
  int left = 0, right = 0, ego_left_of_centre[2] = {0, 0};
  for (uint32_t seed = 1; seed <= 40; ++seed) {
    synth::SceneOptions o = varied(seed, 4);
    const synth::VarietyWorld plain = synth::variety_world(o);
    EXPECT_FALSE(plain.keeps_left);
    EXPECT_EQ(plain.ego.offset, 0.3);
    EXPECT_EQ(lane_traffic(plain).keeps_left, 0) << "seed " << seed << ": without the option, traffic keeps right";
    o.either_side = true;
    const synth::VarietyWorld w = synth::variety_world(o);
    const Lanes l = lane_traffic(w);
    EXPECT_EQ(w.keeps_left ? l.keeps_right : l.keeps_left, 0) << "seed " << seed;
    EXPECT_EQ(w.ahead_lane_y, -w.oncoming_lane_y) << "both lanes as far from the centre line";
    EXPECT_LE(std::abs(w.ego.offset), 0.6);
    ASSERT_EQ(w.bodies.size(), plain.bodies.size()) << "the same draws otherwise";
    EXPECT_EQ(w.wall_y, plain.wall_y);
    (w.keeps_left ? left : right)++;
    ego_left_of_centre[w.keeps_left] += w.ego.offset > 0;
    if (seed <= 2) {  // and the ground truth is as exact as ever
      ASSERT_NO_FATAL_FAILURE(check_log(w, synth::make_scene(o), seed));
    }
  }
  EXPECT_GE(left, 10);
  EXPECT_GE(right, 10);
  for (int side : {0, 1}) {
    const int n = side ? left : right;
    EXPECT_GT(ego_left_of_centre[side], 0) << "the ego's offset does not give the side away";
    EXPECT_LT(ego_left_of_centre[side], n);
  }
}

// A reversed log's ego drives backwards; --reversing-ego gives forward logs such egos too, facing +x all the
// while, with ground truth as exact as ever; a forward-driving ego's world is the one drawn without it.
TEST(SynthVarietyTest, ReversingEgoDrivesBackwardsHalfTheMovingEgos) {
  int backwards = 0, forwards = 0, checked = 0, beyond_margin = 0;
  for (uint32_t seed = 1; seed <= 40; ++seed) {
    synth::SceneOptions o = varied(seed, 4);
    const synth::VarietyWorld plain = synth::variety_world(o);
    EXPECT_EQ(plain.ego.direction, 1.0);
    o.reversing_ego = true;
    const synth::VarietyWorld w = synth::variety_world(o);
    EXPECT_EQ(w.ego.speed, plain.ego.speed) << "seed " << seed;
    if (w.ego.direction > 0) {
      ASSERT_EQ(w.bodies.size(), plain.bodies.size()) << "seed " << seed << ": the same draws otherwise";
      if (w.ego.speed > 0 && forwards++ < 2) {
        synth::SceneOptions off = o;
        off.reversing_ego = false;
        EXPECT_EQ(synth::make_scene(o)[1].lidar, synth::make_scene(off)[1].lidar)
            << "seed " << seed << ": the same scene";
      }
      continue;
    }
    ASSERT_EQ(w.ego.direction, -1.0);
    ASSERT_GT(w.ego.speed, 0) << "seed " << seed << ": an ego standing still has no gear";
    ++backwards;
    const auto frames = synth::make_scene(o);
    for (size_t f = 0; f + 1 < frames.size(); ++f) {
      EXPECT_LT(frames[f + 1].pose[3], frames[f].pose[3]) << "seed " << seed << ": x falls frame by frame";
      EXPECT_GT(frames[f].pose[0], 0.99f) << "facing +x";
    }
    // Parked cars, poles and trees line the road the ego reverses into, over a long log too (10 s: up to
    // 200 m, beyond the static margin of the road ahead of x = 0).
    synth::SceneOptions long_log = o;
    long_log.frames = 100;
    const synth::VarietyWorld far = synth::variety_world(long_log);
    const double ego_end = -far.ego.speed * 9.9;
    double behind = 0;
    for (const synth::Mover& m : far.bodies)
      if (m.speed0 == 0 && m.accel == 0) behind = std::min(behind, m.ref.x);
    EXPECT_LT(behind, ego_end) << "seed " << seed << ": no static body behind where the ego ends";
    beyond_margin += ego_end < -(o.max_range + 10.0);
    if (checked++ < 2) {
      ASSERT_NO_FATAL_FAILURE(check_log(w, frames, seed));
    }
  }
  EXPECT_GE(backwards, 8);
  EXPECT_GE(forwards, 8);
  EXPECT_GE(beyond_margin, 3) << "too few egos reverse beyond the margin for the static check to mean anything";
  // The switch only changes a varied scene; without --variety the command refuses it and writes nothing.
  const test::ScratchDir dir("reversing_ego");
  const std::string out = dir / "r.h5";
  const std::string cmd = std::string(FLOW4D_CLI_PATH) + " synth --reversing-ego --out " + out + " 2> /dev/null";
  EXPECT_NE(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_FALSE(fs::exists(out));
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(SynthVarietyTest, SameSeedSameBytes) {
  const test::ScratchDir scratch("synth_variety");  // removed on every exit, a failed ASSERT's too
  const fs::path dir = scratch.path();
  const synth::SceneOptions o = varied(9, 3);
  synth::write_log((dir / "a.h5").string(), synth::make_scene(o), true);
  synth::write_log((dir / "b.h5").string(), synth::make_scene(o), true);
  EXPECT_EQ(read_bytes(dir / "a.h5"), read_bytes(dir / "b.h5"));
  // The command line gives the same file.
  const std::string cmd = std::string(FLOW4D_CLI_PATH) + " synth --variety --seed 9 --frames 3 --out " +
                          (dir / "c.h5").string() + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_EQ(read_bytes(dir / "a.h5"), read_bytes(dir / "c.h5"));
  synth::SceneOptions other = o;
  other.seed = 10;
  EXPECT_NE(synth::make_scene(other)[0].lidar, synth::make_scene(o)[0].lidar);
  other = o;
  other.variety = false;
  EXPECT_NE(synth::make_scene(other)[0].lidar, synth::make_scene(o)[0].lidar);
}

uint64_t fnv(uint64_t h, const void* p, size_t n) {
  const auto* b = static_cast<const unsigned char*>(p);
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

// Hashes of make_scene's output recorded from the generator before the variety switch existed: without
// it the scenes stay what existing tests and measured numbers were made with. Floating-point results can
// differ where the compiler contracts multiply-adds (-march=native with FMA, aarch64), so only x86-64
// builds without FMA compare them; `flow4d synth` files were also compared with cmp when the switch came.
TEST(SynthVarietyTest, VarietyOffIsUnchanged) {
#if !defined(__x86_64__) || defined(__FMA__)
  GTEST_SKIP() << "hashes recorded for x86-64 without FMA";
#endif
  struct Case {
    bool av2;
    int frames;
    uint32_t seed;
    uint64_t hash;
  };
  for (const Case c : {Case{false, 3, 1, 0xf8418623c548df14ull}, Case{false, 4, 7, 0xda3eabc41738718dull},
                       Case{true, 2, 5, 0x2c2b0f049fdd182cull}}) {
    synth::SceneOptions o = c.av2 ? synth::SceneOptions::av2() : synth::SceneOptions::tiny();
    o.frames = c.frames;
    o.seed = c.seed;
    uint64_t h = 1469598103934665603ull;
    for (const io::FrameData& f : synth::make_scene(o)) {
      h = fnv(h, f.timestamp.data(), f.timestamp.size());
      h = fnv(h, f.pose.data(), sizeof(float) * 16);
      h = fnv(h, f.lidar.data(), f.lidar.size() * sizeof(float));
      h = fnv(h, f.flow.data(), f.flow.size() * sizeof(float));
      h = fnv(h, f.ground_mask.data(), f.ground_mask.size());
      h = fnv(h, f.flow_is_valid.data(), f.flow_is_valid.size());
      h = fnv(h, f.flow_category_indices.data(), f.flow_category_indices.size());
      h = fnv(h, f.instance.data(), f.instance.size() * sizeof(int32_t));
    }
    EXPECT_EQ(h, c.hash) << (c.av2 ? "av2" : "tiny") << " scale, seed " << c.seed;
  }
}

}  // namespace
}  // namespace flow4d
