#include "model/window_input.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "flow4d/error.h"
#include "core/rigid.h"
#include "host_ref/voxelize.h"

namespace flow4d::model {

std::vector<size_t> window_indices(size_t target, uint32_t num_frames, size_t total) {
  if (target + 1 >= total)
    throw Error("frame " + std::to_string(target) + " has no next frame to predict flow towards");
  std::vector<size_t> w;
  for (int64_t i = int64_t(target) - int64_t(num_frames) + 2; i <= int64_t(target) + 1; ++i)
    w.push_back(size_t(std::max<int64_t>(0, i)));
  return w;
}

Transform relative_transform(const std::array<float, 16>& from, const std::array<float, 16>& to) {
  Eigen::Matrix4d a, b;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a(r, c) = double(from[r * 4 + c]), b(r, c) = double(to[r * 4 + c]);
  const Eigen::Matrix4d t = b.inverse() * a;
  Transform out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out.m[r][c] = float(t(r, c));
  return out;
}

uint32_t ModelInput::pc0_offset() const {
  uint32_t base = 0;
  for (size_t t = 0; t + 2 < points.size(); ++t) base += uint32_t(points[t].size() / 3);
  return base;
}

ModelInput prepare_input(std::span<const LogFrame> window, const ModelConfig& config) {
  if (window.size() != config.num_frames())
    throw Error("the model needs " + std::to_string(config.num_frames()) + " frames, got " +
                std::to_string(window.size()));
  ModelInput in;
  const LogFrame& pc1 = window.back();
  for (size_t f = 0; f < window.size(); ++f) {
    const LogFrame& fr = window[f];
    if (fr.xyz.size() % 3) throw Error("frame " + std::to_string(f) + ": points are not a multiple of 3 floats");
    const size_t n = fr.xyz.size() / 3;
    if (!fr.ground.empty() && fr.ground.size() != n)
      throw Error("frame " + std::to_string(f) + ": ground mask has " + std::to_string(fr.ground.size()) +
                  " entries for " + std::to_string(n) + " points");
    core::check_rigid(fr.pose, "frame " + std::to_string(f));
    std::vector<float> kept;
    kept.reserve(fr.xyz.size());
    const bool is_pc0 = f + 2 == window.size();
    for (size_t i = 0; i < n; ++i) {
      if (!fr.ground.empty() && fr.ground[i]) continue;
      kept.insert(kept.end(), fr.xyz.begin() + 3 * i, fr.xyz.begin() + 3 * i + 3);
      if (is_pc0) in.pc0_kept.push_back(uint32_t(i));
    }
    in.points.push_back(std::move(kept));
    in.to_reference.push_back(f + 1 == window.size() ? Transform::identity() : relative_transform(fr.pose, pc1.pose));
    if (is_pc0) in.pc0_points = uint32_t(n);
  }
  in.pc0_to_pc1 = in.to_reference[window.size() - 2];
  return in;
}

SceneFlow compose_flow(std::span<const float> pc0_xyz, const ModelInput& in, const ModelOutput& out) {
  SceneFlow s;
  const size_t n = pc0_xyz.size() / 3;
  s.flow.resize(3 * n);
  s.is_dynamic.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const auto p = ref::warp_point(in.pc0_to_pc1, pc0_xyz[3 * i], pc0_xyz[3 * i + 1], pc0_xyz[3 * i + 2]);
    for (int a = 0; a < 3; ++a) s.flow[3 * i + a] = p[a] - pc0_xyz[3 * i + a];
  }
  for (size_t j = 0; j < in.pc0_kept.size(); ++j) {
    if (out.pc0_site[j] < 0) continue;
    const size_t i = in.pc0_kept[j];
    const float* r = &out.residual[3 * j];
    for (int a = 0; a < 3; ++a) s.flow[3 * i + a] += r[a];
    s.is_dynamic[i] = std::sqrt(double(r[0]) * r[0] + double(r[1]) * r[1] + double(r[2]) * r[2]) >= 0.05;
  }
  return s;
}

}  // namespace flow4d::model
