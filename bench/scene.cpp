#include "bench/scene.h"

#include <cmath>
#include <random>

#include "host_ref/kernel_map.h"

namespace flow4d::bench {

namespace {

// Distance along a ray from the sensor at height 1.8 m to the first surface: ground, facades at
// y = +-14 m, tree crowns (spheres), or a car box. 0 where nothing is hit within 60 m.
float cast(float ox, float dx, float dy, float dz, const std::vector<std::array<float, 4>>& cars,
           const std::vector<std::array<float, 4>>& trees) {
  const float h = 1.8f;
  float best = 60.0f;
  if (dz < 0) best = std::min(best, h / -dz);
  for (float wall : {14.0f, -14.0f})
    if (dy * wall > 0) best = std::min(best, wall / dy);
  for (const auto& t : trees) {  // sphere (x, y, z, radius) relative to the road, shifted by the ego's x
    const float cx = t[0] - ox, cy = t[1], cz = t[2] - h;
    const float b = cx * dx + cy * dy + cz * dz, c = cx * cx + cy * cy + cz * cz - t[3] * t[3];
    const float disc = b * b - c;
    if (disc >= 0 && b - std::sqrt(disc) > 0) best = std::min(best, b - std::sqrt(disc));
  }
  for (const auto& c : cars) {  // axis-aligned box (x0, y0, length 4.5, width 1.8, height 1.5), slab test
    float t0 = 0, t1 = best;
    const float lo[3] = {c[0] - ox, c[1], -h}, hi[3] = {c[0] - ox + 4.5f, c[1] + 1.8f, -h + 1.5f}, d[3] = {dx, dy, dz};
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
    if (hit && t0 > 0) best = std::min(best, t0);
  }
  return best < 60.0f ? best : 0.0f;
}

}  // namespace

Scene lidar_scene(int frames, int points_per_frame, unsigned seed) {
  Scene s;
  s.spec.frames = uint32_t(frames);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<std::array<float, 4>> cars;
  for (int i = 0; i < 24; ++i) cars.push_back({-50 + u(rng) * 100, (u(rng) < 0.5f ? 8.0f : -10.0f) + u(rng), 0, 0});
  std::vector<std::array<float, 4>> trees;
  for (int i = 0; i < 60; ++i)
    trees.push_back({-55 + u(rng) * 110, (u(rng) < 0.5f ? 11.5f : -11.5f) + u(rng), 4.0f + u(rng) * 2, 1.5f + u(rng) * 1.5f});
  // Beams spread over elevation; about 1500 azimuth steps each, so more points mean more rings.
  const int beams = std::max(16, points_per_frame / 1500);
  const int per_beam = points_per_frame / beams;
  for (int f = 0; f < frames; ++f) {
    std::vector<float> pts;
    const float ego_x = 1.0f * f;  // driving at 10 m/s
    for (int b = 0; b < beams; ++b) {
      const float elev = (-25.0f + 40.0f * b / (beams - 1)) * 3.14159265f / 180.0f;
      for (int i = 0; i < per_beam; ++i) {
        const float az = 2 * 3.14159265f * (i + 0.5f * u(rng)) / per_beam;
        const float dx = std::cos(elev) * std::cos(az), dy = std::cos(elev) * std::sin(az), dz = std::sin(elev);
        float r = cast(ego_x, dx, dy, dz, cars, trees);
        if (r <= 0) continue;
        r += 0.03f * (u(rng) - 0.5f) * r * 0.1f;  // range noise grows with distance, as on a real sensor
        // Points in the sensor frame (z = 0 at the sensor, the range is -3.2 .. 3.2 m).
        pts.insert(pts.end(), {r * dx, r * dy, r * dz});
      }
    }
    s.frames.push_back(std::move(pts));
  }
  return s;
}

std::vector<ref::SiteSet> scene_levels(const Scene& scene) {
  std::vector<ref::FramePoints> frames;
  for (size_t t = 0; t < scene.frames.size(); ++t) frames.push_back({scene.frames[t], ref::Transform::identity(), uint32_t(t)});
  std::vector<ref::SiteSet> levels = {ref::voxelize(frames, scene.spec).sites};
  for (const ref::KernelShape s : {ref::KernelShape{{2, 2, 2, 1}}, ref::KernelShape{{2, 2, 2, 1}},
                                   ref::KernelShape{{2, 2, 2, 1}}, ref::KernelShape{{2, 2, 1, 1}}})
    levels.push_back(ref::downsample(levels.back(), s).out);
  return levels;
}

}  // namespace flow4d::bench
