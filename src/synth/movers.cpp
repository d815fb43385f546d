#include "synth/movers.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace flow4d::synth {

namespace {

constexpr double kSensorHeight = 1.8;  // above the ground; in the ego frame z = 0 is the ground
constexpr double kDt = 0.1;

// Draws from mt19937 by hand (std's distributions differ between standard libraries): the same seed gives
// the same scene with any compiler. Each draw is its own statement, so evaluation order cannot reorder them.
struct Rng {
  std::mt19937 g;
  Rng(uint32_t seed, uint32_t stream) {
    std::seed_seq s{seed, stream};
    g.seed(s);
  }
  double u() { return double(g()) * (1.0 / 4294967296.0); }  // [0, 1)
  double in(double a, double b) { return a + (b - a) * u(); }
  bool chance(double p) { return u() < p; }
  int count(int lo, int hi) { return lo + std::min(hi - lo, int(u() * (hi - lo + 1))); }
  double sign() { return u() < 0.5 ? -1.0 : 1.0; }
  double normal() {  // Box-Muller
    const double a = 1 - u();
    const double b = u();
    return std::sqrt(-2 * std::log(a)) * std::cos(2 * M_PI * b);
  }
};

struct Kind {  // AV2 category and size ranges (m) of a class of bodies
  uint8_t category;
  double len[2], wid[2], hgt[2];
};
constexpr Kind kCar{19, {4.2, 5.0}, {1.75, 2.0}, {1.4, 1.8}};     // REGULAR_VEHICLE
constexpr Kind kTruck{6, {6.5, 9.0}, {2.3, 2.6}, {2.8, 3.6}};     // BOX_TRUCK
constexpr Kind kCyclist{4, {1.6, 1.9}, {0.5, 0.7}, {1.6, 1.85}};  // BICYCLIST
constexpr Kind kWalker{17, {0.4, 0.7}, {0.4, 0.7}, {1.5, 1.9}};   // PEDESTRIAN

Mover body(Rng& r, const Kind& k) {
  Mover m;
  m.category = k.category;
  m.len = r.in(k.len[0], k.len[1]);
  m.wid = r.in(k.wid[0], k.wid[1]);
  m.hgt = r.in(k.hgt[0], k.hgt[1]);
  return m;
}

// Speed from s0 at the first frame to s1 at the last (T s later), linearly: 60% constant, 20% braking, 20%
// accelerating, the change limited to amax m/s^2.
void draw_speed(Rng& r, Mover& m, double lo, double hi, double amax, double T) {
  const double s0 = r.in(lo, hi), kind = r.u();
  double s1 = s0;
  if (kind < 0.2)
    s1 = r.in(lo, s0);
  else if (kind < 0.4)
    s1 = r.in(s0, hi);
  m.speed0 = s0;
  m.accel = T > 0 ? std::clamp((s1 - s0) / T, -amax, amax) : 0.0;
}

// With probability p a constant yaw rate: within max_rate, a lateral acceleration of 4 m/s^2 and a quarter
// turn over the log.
void draw_turn(Rng& r, Mover& m, double p, double max_rate, double T) {
  if (!r.chance(p)) return;
  const double fastest = std::max(m.speed0, m.speed0 + m.accel * T);
  double limit = std::min(max_rate, 4.0 / std::max(fastest, 1.0));
  if (T > 0) limit = std::min(limit, 0.5 * M_PI / T);
  const double sign = r.sign();
  m.yaw_rate = sign * r.in(0.3, 1.0) * limit;
}

// Places m at a time within the log, `ahead` m along x from where the ego is then.
void place(Rng& r, const VarietyWorld& w, Mover& m, double T, double ahead, double y, double heading) {
  m.t_ref = r.in(0, T);
  m.ref = {w.ego.at(m.t_ref).x + ahead, y, heading};
}

// Cars and box trucks in both directions, cars crossing at side streets (right-hand traffic: +x on -y side);
// `busy` scales the counts.
void add_traffic(Rng& r, VarietyWorld& w, double T, double reach, double busy) {
  const int lanes = int(r.count(2, 10) * busy + 0.5);
  for (int i = 0; i < lanes; ++i) {
    const bool truck = r.chance(0.2), oncoming = r.chance(0.5);
    Mover m = body(r, truck ? kTruck : kCar);
    draw_speed(r, m, 0, truck ? 25 : 30, 5, T);
    draw_turn(r, m, 0.25, 0.5, T);
    const double ahead = r.in(-reach, reach), y = (oncoming ? w.oncoming_lane_y : w.ahead_lane_y) + r.in(-0.3, 0.3);
    place(r, w, m, T, ahead, y, oncoming ? M_PI : 0.0);
    w.bodies.push_back(m);
  }
  const int crossing = int(r.count(0, 2) * busy + 0.5);
  for (int i = 0; i < crossing; ++i) {
    Mover m = body(r, kCar);
    draw_speed(r, m, 2, 15, 5, T);
    const double side = r.sign(), ahead = side * r.in(15, std::max(16.0, reach)), y = r.in(-5, 5), dir = r.sign();
    place(r, w, m, T, ahead, y, dir * M_PI / 2);
    w.streets.push_back({m.ref.x - 6, m.ref.x + 6});
    w.bodies.push_back(m);
  }
}

// Cyclists in the bike lanes, pedestrians on the pavements and crossing the road.
void add_vulnerable(Rng& r, VarietyWorld& w, double T, double reach, double busy, double pedestrian_scale) {
  const int cyclists = int(r.count(0, 4) * busy + 0.5);
  for (int i = 0; i < cyclists; ++i) {
    Mover m = body(r, kCyclist);
    draw_speed(r, m, 3, 8, 1.5, T);
    draw_turn(r, m, 0.2, 0.3, T);
    const double side = r.sign(), ahead = r.in(-reach, reach), y = side * 6.3 + r.in(-0.2, 0.2);
    place(r, w, m, T, ahead, y, (side > 0) != w.keeps_left ? M_PI : 0.0);
    w.bodies.push_back(m);
  }
  const int walkers = int(r.count(2, 12) * busy * pedestrian_scale + 0.5);
  for (int i = 0; i < walkers; ++i) {
    Mover m = body(r, kWalker);
    draw_speed(r, m, 0.5, 2.0, 0.5, T);
    draw_turn(r, m, 0.3, 0.6, T);
    const bool across = r.chance(0.35);
    const double side = r.sign(), dir = r.sign();
    if (across) {
      const double ahead = side * r.in(8, 30), y = r.in(-9, 9);
      place(r, w, m, T, ahead, y, dir * M_PI / 2);
    } else {
      const double ahead = r.in(-reach, reach), y = side * r.in(10.2, w.wall_y - 0.6);
      place(r, w, m, T, ahead, y, dir > 0 ? 0.0 : M_PI);
    }
    w.bodies.push_back(m);
  }
}

bool in_street(const VarietyWorld& w, double x, double half) {
  for (const auto& s : w.streets)
    if (x + half > s[0] && x - half < s[1]) return true;
  return false;
}

// Parked cars and vans along both kerbs, poles, trees (a trunk and a crown) on the pavements.
void add_static(Rng& r, VarietyWorld& w, double x0, double x1) {
  const double hundreds = (x1 - x0) / 100;
  const int parked = int(hundreds * r.in(2, 12)), poles = int(hundreds * r.in(3, 12)),
            trees = int(hundreds * r.in(5, 25));
  for (int i = 0; i < parked; ++i) {
    Mover m = body(r, r.chance(0.15) ? kTruck : kCar);
    const double x = r.in(x0, x1), side = r.sign(), y = side * 8.6 + r.in(-0.15, 0.15);
    const double facing = r.chance(0.5) ? 0.0 : M_PI;
    m.ref = {x, y, facing + r.in(-0.05, 0.05)};
    if (!in_street(w, x, 4)) w.bodies.push_back(m);
  }
  for (int i = 0; i < poles; ++i) {
    Mover m;
    m.len = m.wid = r.in(0.15, 0.35);
    m.hgt = r.in(3, 8);
    const double x = r.in(x0, x1), side = r.sign(), y = side * r.in(10.0, 10.6);
    m.ref = {x, y, r.in(0, M_PI)};
    if (!in_street(w, x, 1)) w.bodies.push_back(m);
  }
  for (int i = 0; i < trees; ++i) {
    Mover trunk;
    trunk.len = trunk.wid = r.in(0.25, 0.5);
    const double z = r.in(3.5, 7), radius = r.in(1.2, 2.8);
    const double x = r.in(x0, x1), side = r.sign(), y = side * r.in(10.8, std::max(10.9, w.wall_y - 0.8));
    trunk.hgt = z;
    trunk.ref = {x, y, 0};
    if (in_street(w, x, radius)) continue;
    w.bodies.push_back(trunk);
    w.crowns.push_back({x, y, z, radius});
  }
}

}  // namespace

Pose2 mover_pose(const Mover& m, double t) {
  const double w = m.yaw_rate, a = m.accel, h0 = m.ref.heading, h = h0 + w * (t - m.t_ref);
  if (w == 0) {
    const double dist = m.speed0 * (t - m.t_ref) + 0.5 * a * (t * t - m.t_ref * m.t_ref);
    return {m.ref.x + dist * std::cos(h0), m.ref.y + dist * std::sin(h0), h};
  }
  // An antiderivative of speed(t) (cos, sin)(heading(t)): (s / w) (sin h, -cos h) + (a / w^2) (cos h, sin h).
  const double s0 = m.speed0 + a * m.t_ref, s1 = m.speed0 + a * t, k = a / (w * w);
  const double dx = (s1 * std::sin(h) - s0 * std::sin(h0)) / w + k * (std::cos(h) - std::cos(h0));
  const double dy = (s0 * std::cos(h0) - s1 * std::cos(h)) / w + k * (std::sin(h) - std::sin(h0));
  return {m.ref.x + dx, m.ref.y + dy, h};
}

// Out of line on purpose: inlined into its callers (which GCC does once the symbol is hidden), the same
// source gives poses that differ in the last bit, and every generated scene, the shipped weights' training
// data and their held-out scores are defined by these bits.
[[gnu::noinline]] Pose2 EgoPath::at(double t) const {
  const double w = 2 * M_PI / period, x = direction * speed * t, y = offset + sway * std::sin(w * t + phase);
  const double vy = sway * w * std::cos(w * t + phase);
  // Facing +x either way: a car reversing with velocity (-speed, vy) faces atan2(-vy, speed).
  return {double(float(x)), double(float(y)), speed > 0 ? std::atan2(direction * vy, speed) : 0.0};
}

VarietyWorld variety_world(const SceneOptions& opt) {
  Rng r(opt.seed, 1);
  VarietyWorld w;
  const double T = (opt.frames - 1) * kDt;
  w.ego.speed = r.chance(0.2) ? 0.0 : r.in(0, 20);
  if (w.ego.speed > 0) {  // sway: a heading within 0.12 rad, a lateral acceleration within 2.5 m/s^2
    w.ego.period = r.in(4, 12);
    const double k = w.ego.period / (2 * M_PI);
    w.ego.sway = r.u() * std::min({0.8, 0.12 * w.ego.speed * k, 2.5 * k * k});
    w.ego.phase = r.in(0, 2 * M_PI);
  }
  w.wall_y = r.in(13, 22);
  w.dropout = r.in(0.005, 0.03);
  if (opt.either_side) {  // a stream of its own, so every other draw is the scene's without the option
    Rng side(opt.seed, 3);
    w.keeps_left = side.chance(0.5);
    w.ego.offset = side.in(-0.6, 0.6);
    w.ahead_lane_y = w.keeps_left ? 3.35 : -3.35;
    w.oncoming_lane_y = -w.ahead_lane_y;
  }
  if (opt.reversing_ego && w.ego.speed > 0) {  // its own stream as well
    Rng gear(opt.seed, 4);
    if (gear.chance(0.5)) w.ego.direction = -1;
  }
  // Movers meet the ego at times spread over the log: as many again for every 3 s beyond the first 3 s.
  const double reach = 0.9 * opt.max_range, margin = opt.max_range + 10.0, busy = std::max(1.0, T / 3);
  add_traffic(r, w, T, reach, busy);
  add_vulnerable(r, w, T, reach, busy, opt.pedestrian_scale);
  const double ego_end = w.ego.direction * w.ego.speed * T;
  add_static(r, w, std::min(0.0, ego_end) - margin, std::max(0.0, ego_end) + margin);
  return w;
}

namespace {

struct Placed {  // a body near the sensor, at a frame's time and 0.1 s later
  int index;
  Pose2 now, next;
  double radius;  // of its footprint
};

struct Snapshot {
  std::vector<Placed> bodies;
  std::vector<Crown> crowns;
};

Snapshot snapshot(const VarietyWorld& w, double t, const Pose2& ego, double reach) {
  Snapshot s;
  for (size_t i = 0; i < w.bodies.size(); ++i) {
    const Mover& m = w.bodies[i];
    const Pose2 p = mover_pose(m, t);
    const double radius = 0.5 * std::hypot(m.len, m.wid);
    if (std::hypot(p.x - ego.x, p.y - ego.y) <= reach + radius)
      s.bodies.push_back({int(i), p, mover_pose(m, t + kDt), radius});
  }
  for (const Crown& c : w.crowns)
    if (std::hypot(c.x - ego.x, c.y - ego.y) <= reach + c.r) s.crowns.push_back(c);
  return s;
}

struct Hit {
  double t;
  int body = -1;  // index into Snapshot::bodies, -1 for the ground, facades and crowns
  bool ground = false;
};

// Entry distance of a ray (origin o, unit direction d) into an oriented box, or `best` when it misses.
double box_entry(const Mover& m, const Placed& p, const double o[3], const double d[3], double best) {
  const double rx = p.now.x - o[0], ry = p.now.y - o[1], dxy2 = d[0] * d[0] + d[1] * d[1];
  if (dxy2 > 1e-12) {  // footprint circle against the ray's ground track
    const double along = (rx * d[0] + ry * d[1]) / dxy2, cross = std::abs(rx * d[1] - ry * d[0]) / std::sqrt(dxy2);
    if (cross > p.radius || along * std::sqrt(dxy2) < -p.radius) return best;
  }
  const double c = std::cos(p.now.heading), s = std::sin(p.now.heading);
  const double lo_[3] = {-m.len / 2, -m.wid / 2, 0}, hi_[3] = {m.len / 2, m.wid / 2, m.hgt};
  const double ol[3] = {-(c * rx + s * ry), -(-s * rx + c * ry), o[2]};
  const double dl[3] = {c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]};
  double t0 = 0, t1 = best;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(dl[a]) < 1e-12) {
      if (ol[a] < lo_[a] || ol[a] > hi_[a]) return best;
      continue;
    }
    double ta = (lo_[a] - ol[a]) / dl[a], tb = (hi_[a] - ol[a]) / dl[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return best;
  }
  return t0 > 0 && t0 < best ? t0 : best;
}

Hit cast(const VarietyWorld& w, const Snapshot& sn, const double o[3], const double d[3], double max_range) {
  Hit best{max_range};
  if (d[2] < 0 && -o[2] / d[2] < best.t) best = {-o[2] / d[2], -1, true};
  for (double wall : {w.wall_y, -w.wall_y}) {
    const double t = (wall - o[1]) / d[1];
    if (d[1] * (wall - o[1]) > 0 && t < best.t && !in_street(w, o[0] + t * d[0], 0)) best = {t, -1, false};
  }
  for (const auto& st : w.streets) {  // the side streets' own walls, beyond the facades
    for (double x : st) {
      const double t = (x - o[0]) / d[0];
      if (d[0] * (x - o[0]) > 0 && t < best.t && std::abs(o[1] + t * d[1]) >= w.wall_y) best = {t, -1, false};
    }
  }
  for (const Crown& s : sn.crowns) {
    const double c[3] = {s.x - o[0], s.y - o[1], s.z - o[2]};
    const double b = c[0] * d[0] + c[1] * d[1] + c[2] * d[2];
    const double disc = b * b - (c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - s.r * s.r);
    if (disc >= 0 && b - std::sqrt(disc) > 0 && b - std::sqrt(disc) < best.t) best = {b - std::sqrt(disc), -1, false};
  }
  for (size_t i = 0; i < sn.bodies.size(); ++i) {
    const double t = box_entry(w.bodies[sn.bodies[i].index], sn.bodies[i], o, d, best.t);
    if (t < best.t) best = {t, int(i), false};
  }
  return best;
}

// One sweep from the ego pose e; flow towards the ego pose e1 of 0.1 s later.
void sweep(const SceneOptions& opt, const VarietyWorld& w, const Snapshot& sn, const Pose2& e, const Pose2& e1, Rng& r,
           io::FrameData& fr) {
  const double c = std::cos(e.heading), s = std::sin(e.heading), c1 = std::cos(e1.heading), s1 = std::sin(e1.heading);
  const double o[3] = {e.x, e.y, kSensorHeight};
  for (int b = 0; b < opt.beams; ++b) {
    const double deg = opt.elevation_min + (opt.elevation_max - opt.elevation_min) * b / std::max(1, opt.beams - 1);
    const double elev = deg * M_PI / 180.0;
    for (int a = 0; a < opt.azimuth_steps; ++a) {
      const double az = 2 * M_PI * (a + 0.5 * r.u()) / opt.azimuth_steps + e.heading;
      const double d[3] = {std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az), std::sin(elev)};
      const double lost = r.u(), noise = r.normal();
      const Hit h = cast(w, sn, o, d, opt.max_range);
      if (h.t >= opt.max_range || lost < w.dropout) continue;
      const double range = std::max(0.05, h.t + w.range_sigma * noise);
      const double wp[3] = {o[0] + range * d[0], o[1] + range * d[1], o[2] + range * d[2]};
      const double lx = wp[0] - e.x, ly = wp[1] - e.y;  // world -> this frame's ego frame
      const float p[3] = {float(c * lx + s * ly), float(-s * lx + c * ly), float(wp[2])};
      fr.lidar.insert(fr.lidar.end(), p, p + 3);
      fr.ground_mask.push_back(h.ground ? 1 : 0);
      double nx = wp[0], ny = wp[1];  // where this surface point is 0.1 s later (world)
      uint8_t category = 0;
      int32_t instance = 0;
      if (h.body >= 0) {
        const Placed& pl = sn.bodies[h.body];
        category = w.bodies[pl.index].category;
        instance = category ? pl.index + 1 : 0;
        const double bc = std::cos(pl.now.heading), bs = std::sin(pl.now.heading);
        const double u = bc * (wp[0] - pl.now.x) + bs * (wp[1] - pl.now.y),
                     v = -bs * (wp[0] - pl.now.x) + bc * (wp[1] - pl.now.y);
        const double nc = std::cos(pl.next.heading), ns = std::sin(pl.next.heading);
        nx = pl.next.x + nc * u - ns * v;
        ny = pl.next.y + ns * u + nc * v;
      }
      fr.flow_category_indices.push_back(category);
      fr.instance.push_back(instance);
      const double mx = nx - e1.x, my = ny - e1.y;  // in the next frame's ego frame
      const double q[3] = {c1 * mx + s1 * my, -s1 * mx + c1 * my, wp[2]};
      for (int k = 0; k < 3; ++k) fr.flow.push_back(float(q[k] - p[k]));
    }
  }
}

}  // namespace

std::vector<io::FrameData> make_variety_scene(const SceneOptions& opt) {
  const VarietyWorld w = variety_world(opt);
  Rng r(opt.seed, 2);
  std::vector<io::FrameData> frames;
  for (int f = 0; f < opt.frames; ++f) {
    const double time = f * kDt;
    const Pose2 e = w.ego.at(time), e1 = w.ego.at(time + kDt);
    io::FrameData fr;
    fr.timestamp = std::to_string(315966265259836000ull + uint64_t(f) * 100000000ull);
    const float c = float(std::cos(e.heading)), s = float(std::sin(e.heading));
    fr.pose = {c, -s, 0, float(e.x), s, c, 0, float(e.y), 0, 0, 1, 0, 0, 0, 0, 1};
    sweep(opt, w, snapshot(w, time, e, opt.max_range + 1.0), e, e1, r, fr);
    fr.flow_is_valid.assign(fr.points(), f + 1 < opt.frames ? 1 : 0);
    if (f + 1 == opt.frames) drop_ground_truth(fr);  // the last frame has no successor
    frames.push_back(std::move(fr));
  }
  return frames;
}

}  // namespace flow4d::synth
