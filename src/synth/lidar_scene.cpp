#include "synth/lidar_scene.h"

#include "io/output_path.h"

#include <hdf5.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <random>

#include "flow4d/error.h"
#include "synth/movers.h"

namespace flow4d::synth {

namespace {

constexpr float kSensorHeight = 1.8f;  // above the ground, in the ego frame z = 0 is the ground
constexpr double kDt = 0.1;
// AV2 category indices (1 + position in the sorted category list).
constexpr uint8_t kBicyclist = 4, kBoxTruck = 6, kPedestrian = 17, kRegularVehicle = 19;

struct Box {  // axis-aligned in the world, moving with velocity (vx, vy); category 0 = static structure
  float x, y, len, wid, hgt, vx, vy;
  uint8_t category;
};
struct Sphere {
  float x, y, z, r;
};

struct World {
  std::vector<Box> cars;
  std::vector<Sphere> trees;
  float wall_y = 14.0f;
};

// First hit along a ray from `o` (world) with unit direction d; returns distance and what was hit.
struct Hit {
  float t = 0;
  int box = -1;  // car index, or -1 for static structure
  bool ground = false;
};

Hit cast(const World& w, const float o[3], const float d[3], float max_range, double time) {
  Hit best{max_range, -1, false};
  if (d[2] < 0) {
    const float t = -o[2] / d[2];
    if (t < best.t) best = {t, -1, true};
  }
  for (float wall : {w.wall_y, -w.wall_y}) {
    if (d[1] * (wall - o[1]) > 0) {
      const float t = (wall - o[1]) / d[1];
      if (t < best.t) best = {t, -1, false};
    }
  }
  for (const Sphere& s : w.trees) {
    const float c[3] = {s.x - o[0], s.y - o[1], s.z - o[2]};
    const float b = c[0] * d[0] + c[1] * d[1] + c[2] * d[2];
    const float disc = b * b - (c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - s.r * s.r);
    if (disc >= 0) {
      const float t = b - std::sqrt(disc);
      if (t > 0 && t < best.t) best = {t, -1, false};
    }
  }
  for (size_t i = 0; i < w.cars.size(); ++i) {
    const Box& bx = w.cars[i];
    const float x0 = bx.x + float(bx.vx * time), y0 = bx.y + float(bx.vy * time);
    const float lo[3] = {x0 - o[0], y0 - o[1], -o[2]}, hi[3] = {x0 + bx.len - o[0], y0 + bx.wid - o[1], bx.hgt - o[2]};
    float t0 = 0, t1 = best.t;
    bool hit = true;
    for (int a = 0; a < 3 && hit; ++a) {
      if (std::abs(d[a]) < 1e-9f) {
        hit = lo[a] <= 0 && 0 <= hi[a];
        continue;
      }
      float ta = lo[a] / d[a], tb = hi[a] / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      hit = t0 <= t1;
    }
    if (hit && t0 > 0 && t0 < best.t) best = {t0, int(i), false};
  }
  return best;
}

}  // namespace

SceneOptions SceneOptions::tiny() {
  SceneOptions o;
  o.beams = 16;
  o.azimuth_steps = 360;
  o.max_range = 40.0f;
  o.moving_cars = 3;
  return o;
}

SceneOptions SceneOptions::av2() {
  SceneOptions o;
  o.beams = 64;
  o.azimuth_steps = 1700;
  o.max_range = 51.2f;
  return o;
}

void drop_ground_truth(io::FrameData& f) {
  f.flow.clear();
  f.flow_is_valid.clear();
  f.flow_category_indices.clear();
  f.instance.clear();
}

std::vector<io::FrameData> make_scene(const SceneOptions& opt) {
  if (opt.frames < 1 || opt.frames > 1000) throw Error("synthetic scene: frames must be 1 to 1000");
  if (opt.beams < 1 || opt.azimuth_steps < 1) throw Error("synthetic scene: beams and azimuth steps must be positive");
  if (!(opt.elevation_max > opt.elevation_min) || opt.elevation_min < -90 || opt.elevation_max > 90)
    throw Error("synthetic scene: the vertical field of view must be within -90..90 degrees, min < max");
  if (opt.variety) return make_variety_scene(opt);
  std::mt19937 rng(opt.seed);
  std::uniform_real_distribution<float> u(0, 1);
  World w;
  const float road = float(opt.ego_speed * opt.frames * kDt) + 60;
  auto along = [&] { return -60 + u(rng) * (road + 60); };
  for (int i = 0; i < 16; ++i)  // parked cars along both kerbs: static foreground
    w.cars.push_back({along(), (u(rng) < 0.5f ? 8.0f : -9.8f), 4.5f, 1.8f, 1.5f, 0, 0, kRegularVehicle});
  for (int i = 0; i < 12; ++i)  // poles and sign posts: static background
    w.cars.push_back({along(), (u(rng) < 0.5f ? 10.2f : -10.6f), 0.25f, 0.25f, 4.0f, 0, 0, 0});
  for (int i = 0; i < opt.moving_cars; ++i) {  // traffic in both lanes, 5 to 15 m/s; every third a box truck
    const bool same = i % 2 == 0, truck = i % 3 == 2;
    const float speed = 5 + 10 * u(rng);
    w.cars.push_back({-40 + u(rng) * 80, same ? -3.5f : 1.7f, truck ? 7.5f : 4.5f, truck ? 2.4f : 1.8f,
                      truck ? 3.0f : 1.5f, same ? speed : -speed, 0, truck ? kBoxTruck : kRegularVehicle});
  }
  for (int i = 0; i < 3; ++i)  // cyclists in the bike lanes, 4 to 7 m/s
    w.cars.push_back({-30 + u(rng) * 60, i % 2 ? 5.6f : -6.2f, 1.8f, 0.6f, 1.7f,
                      (i % 2 ? -1.0f : 1.0f) * (4 + 3 * u(rng)), 0, kBicyclist});
  for (int i = 0; i < 5; ++i)  // pedestrians on the pavements and crossing, 1 to 1.6 m/s
    w.cars.push_back({-25 + u(rng) * 50, -12 + u(rng) * 24, 0.5f, 0.5f, 1.75f, 0.3f * (u(rng) - 0.5f),
                      (u(rng) < 0.5f ? 1.0f : -1.0f) * (1.0f + 0.6f * u(rng)), kPedestrian});
  for (int i = 0; i < 50; ++i)
    w.trees.push_back({-60 + u(rng) * (road + 60), (u(rng) < 0.5f ? 11.5f : -11.5f), 4.5f + u(rng) * 2, 1.5f + u(rng)});

  std::vector<io::FrameData> frames;
  for (int f = 0; f < opt.frames; ++f) {
    const double time = f * kDt;
    const double ego_x = opt.ego_speed * time, ego_yaw = 0.02 * std::sin(0.5 * time);
    io::FrameData fr;
    fr.timestamp = std::to_string(315966265259836000ull + uint64_t(f) * 100000000ull);
    const double c = std::cos(ego_yaw), s = std::sin(ego_yaw);
    fr.pose = {float(c), float(-s), 0, float(ego_x), float(s), float(c), 0, 0.3f, 0, 0, 1, 0, 0, 0, 0, 1};
    const float origin[3] = {float(ego_x), 0.3f, kSensorHeight};
    for (int b = 0; b < opt.beams; ++b) {
      const double deg = opt.elevation_min + (opt.elevation_max - opt.elevation_min) * b / std::max(1, opt.beams - 1);
      const float elev = float(deg * M_PI / 180.0);
      for (int a = 0; a < opt.azimuth_steps; ++a) {
        const float az = float(2 * M_PI * (a + u(rng) * 0.5) / opt.azimuth_steps + ego_yaw);
        const float d[3] = {std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az), std::sin(elev)};
        const Hit h = cast(w, origin, d, opt.max_range, time);
        if (h.t >= opt.max_range) continue;
        const float range = h.t + 0.02f * (u(rng) - 0.5f);
        const double wx = origin[0] + range * d[0], wy = origin[1] + range * d[1], wz = origin[2] + range * d[2];
        // World -> ego frame of this frame (inverse of the pose, a rotation about z and a translation).
        const double lx = wx - ego_x, ly = wy - 0.3;
        const float p[3] = {float(c * lx + s * ly), float(-s * lx + c * ly), float(wz)};
        fr.lidar.insert(fr.lidar.end(), p, p + 3);
        fr.ground_mask.push_back(h.ground ? 1 : 0);
        fr.flow_category_indices.push_back(h.box >= 0 ? w.cars[h.box].category : 0);
        fr.instance.push_back(h.box >= 0 && w.cars[h.box].category ? h.box + 1 : 0);
        // Ground truth: where this surface point is at t + 0.1 s, in that frame's ego coordinates.
        double nx = wx, ny = wy;
        if (h.box >= 0) nx += w.cars[h.box].vx * kDt, ny += w.cars[h.box].vy * kDt;
        const double t1 = time + kDt, ex = opt.ego_speed * t1, yaw1 = 0.02 * std::sin(0.5 * t1);
        const double c1 = std::cos(yaw1), s1 = std::sin(yaw1), mx = nx - ex, my = ny - 0.3;
        const double q[3] = {c1 * mx + s1 * my, -s1 * mx + c1 * my, wz};
        for (int k = 0; k < 3; ++k) fr.flow.push_back(float(q[k] - p[k]));
        fr.flow_is_valid.push_back(f + 1 < opt.frames ? 1 : 0);
      }
    }
    if (f + 1 == opt.frames) drop_ground_truth(fr);  // the last frame has no successor
    frames.push_back(std::move(fr));
  }
  return frames;
}

namespace {
// No modification times in the file (H5Pset_obj_track_times): the same seed must give the same bytes.
void write_dataset(hid_t g, const char* name, hid_t file_type, hid_t mem_type, const void* data, hsize_t rows,
                   hsize_t cols) {
  const hsize_t dims[2] = {rows, cols};
  const hid_t space = H5Screate_simple(cols ? 2 : 1, dims, nullptr);
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_obj_track_times(dcpl, false);
  const hid_t ds = H5Dcreate2(g, name, file_type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  H5Pclose(dcpl);
  const herr_t r = ds >= 0 && rows ? H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) : 0;
  if (ds >= 0) H5Dclose(ds);
  H5Sclose(space);
  if (ds < 0 || r < 0) throw Error(std::string("cannot write dataset ") + name);
}

// A per-point field, where the frame has it (a log read back may lack some: the real sample has no
// instance ids); a field of another length than the points is refused, never read past its end.
template <class T>
void write_field(hid_t g, const io::FrameData& f, const char* name, hid_t file_type, hid_t mem_type,
                 const std::vector<T>& v, hsize_t cols) {
  if (v.empty()) return;
  const hsize_t n = f.points();
  if (v.size() != n * std::max<hsize_t>(cols, 1))
    throw Error("frame " + f.timestamp + ": " + name + " has " + std::to_string(v.size()) + " values for " +
                std::to_string(n) + " points");
  write_dataset(g, name, file_type, mem_type, v.data(), n, cols);
}
}  // namespace

void add_eval_masks(std::vector<io::FrameData>& frames, int every, float radius) {
  for (size_t i = size_t(every) - 1; i + 1 < frames.size(); i += size_t(every)) {
    io::FrameData& f = frames[i];
    f.eval_mask.assign(f.points(), 0);
    for (size_t k = 0; k < f.points(); ++k) f.eval_mask[k] = std::hypot(f.lidar[3 * k], f.lidar[3 * k + 1]) <= radius;
  }
}

void write_log(const std::string& path, const std::vector<io::FrameData>& frames, bool force) {
  io::check_output_path(path, force);
  const hid_t file = io::create_memory_file(path);  // written whole, with checked I/O, at the end
  hid_t boolean = H5Tenum_create(H5T_NATIVE_INT8);
  int8_t v = 0;
  H5Tenum_insert(boolean, "FALSE", &v);
  v = 1;
  H5Tenum_insert(boolean, "TRUE", &v);
  try {
    for (size_t i = 0; i < frames.size(); ++i) {
      const io::FrameData& f = frames[i];
      const hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
      H5Pset_obj_track_times(gcpl, false);
      const hid_t g = H5Gcreate2(file, f.timestamp.c_str(), H5P_DEFAULT, gcpl, H5P_DEFAULT);
      H5Pclose(gcpl);
      if (g < 0) throw Error("cannot create group " + f.timestamp);
      const hsize_t n = f.points();
      write_dataset(g, "lidar", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, f.lidar.data(), n, 3);
      write_field(g, f, "ground_mask", boolean, boolean, f.ground_mask, 0);
      write_dataset(g, "pose", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, f.pose.data(), 4, 4);
      write_field(g, f, "flow", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, f.flow, 3);
      write_field(g, f, "flow_is_valid", boolean, boolean, f.flow_is_valid, 0);
      write_field(g, f, "flow_category_indices", H5T_STD_U8LE, H5T_NATIVE_UINT8, f.flow_category_indices, 0);
      write_field(g, f, "flow_instance_id", H5T_STD_I32LE, H5T_NATIVE_INT32, f.instance, 0);
      write_field(g, f, "eval_mask", boolean, boolean, f.eval_mask, 0);
      if (i + 1 < frames.size()) {  // ego1_SE3_ego0, as OpenSceneFlow stores it
        const io::FrameData& next = frames[i + 1];
        double a[4][4], b[4][4];
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) a[r][c] = f.pose[r * 4 + c], b[r][c] = next.pose[r * 4 + c];
        // inv(b) for a rigid b: [R^T, -R^T t]
        float m[16];
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 4; ++c) {
            double acc = 0;
            for (int k = 0; k < 3; ++k) acc += b[k][r] * (a[k][c] - (c == 3 ? b[k][3] : 0));
            m[r * 4 + c] = float(acc);
          }
        }
        m[12] = m[13] = m[14] = 0;
        m[15] = 1;
        write_dataset(g, "ego_motion", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, m, 4, 4);
      }
      H5Gclose(g);
    }
  } catch (...) {
    H5Tclose(boolean);
    H5Fclose(file);
    throw;
  }
  H5Tclose(boolean);
  io::save_memory_file(file, path, io::existing_for(force));
}

}  // namespace flow4d::synth
