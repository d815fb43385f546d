#include "eval/render.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "eval/bev_annotations.h"
#include "flow4d/error.h"
#include "io/output_path.h"

namespace flow4d::eval {

namespace {

// The Middlebury wheel: red -> yellow -> green -> cyan -> blue -> magenta -> red in 55 steps, segment
// lengths 15, 6, 4, 11, 13, 6 (Baker et al., "A Database and Evaluation Methodology for Optical Flow").
std::vector<std::array<double, 3>> make_wheel() {
  std::vector<std::array<double, 3>> w;
  const int RY = 15, YG = 6, GC = 4, CB = 11, BM = 13, MR = 6;
  for (int i = 0; i < RY; ++i) w.push_back({255, 255.0 * i / RY, 0});
  for (int i = 0; i < YG; ++i) w.push_back({255 - 255.0 * i / YG, 255, 0});
  for (int i = 0; i < GC; ++i) w.push_back({0, 255, 255.0 * i / GC});
  for (int i = 0; i < CB; ++i) w.push_back({0, 255 - 255.0 * i / CB, 255});
  for (int i = 0; i < BM; ++i) w.push_back({255.0 * i / BM, 0, 255});
  for (int i = 0; i < MR; ++i) w.push_back({255, 0, 255 - 255.0 * i / MR});
  return w;
}

}  // namespace

std::array<uint8_t, 3> flow_color(double u, double v, double max_magnitude) {
  static const auto wheel = make_wheel();
  if (!std::isfinite(u) || !std::isfinite(v)) return {0, 0, 0};
  const double rad = std::min(1.0, std::sqrt(u * u + v * v) / max_magnitude);
  // Image convention: u to the right, v down. In the bird's-eye view forward (x) is up and left (y) is
  // left, so the image vector is (-v, -u).
  const double iu = -v, iv = -u;
  const double a = std::atan2(-iv, -iu) / M_PI;  // -1 .. 1
  const double fk = (a + 1) / 2 * double(wheel.size() - 1);
  const int k0 = int(std::floor(fk)), k1 = (k0 + 1) % int(wheel.size());
  const double f = fk - k0;
  std::array<uint8_t, 3> out;
  for (int c = 0; c < 3; ++c) {
    const double col = ((1 - f) * wheel[k0][c] + f * wheel[k1][c]) / 255.0;
    out[c] = uint8_t(std::lround(255 * (1 - rad * (1 - col))));  // towards white as the motion shrinks
  }
  return out;
}

std::array<uint8_t, 3> error_color(double e, double max_error) {
  const double t = std::isfinite(e) ? std::clamp(e / max_error, 0.0, 1.0) : 1.0;
  return {uint8_t(std::lround(255 * std::min(1.0, 2 * t))), uint8_t(std::lround(255 * std::max(0.0, 2 * t - 1))), 0};
}

std::array<int, 2> bev_pixel(float x, float y, const BevOptions& o) {
  const float scale = o.pixels / (2 * o.range);
  const int col = int(std::floor((o.range - y) * scale)), row = int(std::floor((o.range - x) * scale));
  if (col < 0 || row < 0 || col >= o.pixels || row >= o.pixels) return {-1, -1};
  return {col, row};
}

io::Image render_bev(std::span<const float> points, std::span<const float> pred, std::span<const float> gt,
                     std::span<const float> pose_flow, std::span<const uint8_t> mask, const BevOptions& o) {
  const size_t n = points.size() / 3;
  if (pred.size() != 3 * n || pose_flow.size() != 3 * n || (!gt.empty() && gt.size() != 3 * n) ||
      (!mask.empty() && mask.size() != n))
    throw Error("render: points, flows and mask disagree on the number of points");
  if (!(o.range > 0) || o.pixels < 16 || o.pixels > 8192 || !(o.max_flow > 0))
    throw Error("render: bad picture options");
  const bool truth = !gt.empty();
  const int panels = truth ? 3 : 1;
  io::Image img(o.pixels * panels + 2 * (panels - 1), o.pixels, 40, 40, 40);  // dark separators
  for (int p = 0; p < panels; ++p)
    for (int y = 0; y < o.pixels; ++y)
      for (int x = 0; x < o.pixels; ++x) {
        uint8_t* px = img.at(p * (o.pixels + 2) + x, y);
        px[0] = px[1] = px[2] = 0;
      }
  auto plot = [&](int panel, size_t i, std::array<uint8_t, 3> c) {
    const auto [col, row] = bev_pixel(points[3 * i], points[3 * i + 1], o);
    if (col < 0) return;
    uint8_t* px = img.at(panel * (o.pixels + 2) + col, row);
    px[0] = c[0], px[1] = c[1], px[2] = c[2];
  };
  for (size_t i = 0; i < n; ++i) {
    if (!mask.empty() && !mask[i]) continue;
    if (!std::isfinite(points[3 * i]) || !std::isfinite(points[3 * i + 1])) continue;
    const double pu = pred[3 * i] - pose_flow[3 * i], pv = pred[3 * i + 1] - pose_flow[3 * i + 1];
    if (!truth) {
      plot(0, i, flow_color(pu, pv, o.max_flow));
      continue;
    }
    const double gu = gt[3 * i] - pose_flow[3 * i], gv = gt[3 * i + 1] - pose_flow[3 * i + 1];
    plot(0, i, flow_color(gu, gv, o.max_flow));
    plot(1, i, flow_color(pu, pv, o.max_flow));
    double e = 0;
    for (int a = 0; a < 3; ++a) e += double(pred[3 * i + a] - gt[3 * i + a]) * (pred[3 * i + a] - gt[3 * i + a]);
    plot(2, i, error_color(std::sqrt(e), o.max_error));
  }
  if (truth) {
    annotate_panel(img, 0, "ground truth", PanelKind::Motion, o);
    annotate_panel(img, o.pixels + 2, "prediction", PanelKind::Motion, o);
    annotate_panel(img, 2 * (o.pixels + 2), "error", PanelKind::Error, o);
  } else {
    annotate_panel(img, 0, "prediction", PanelKind::Motion, o);
  }
  return img;
}

void write_ply(const std::string& path, std::span<const float> points, std::span<const float> flow,
               std::span<const float> pose_flow, float max_flow, io::Existing existing) {
  const size_t n = points.size() / 3;
  if (flow.size() != 3 * n || pose_flow.size() != 3 * n) throw Error("ply: points and flow disagree");
  std::ostringstream f;
  f << "ply\nformat ascii 1.0\ncomment flow4d-vk: colour = motion relative to the ego vehicle (Middlebury wheel)\n"
    << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n"
    << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  for (size_t i = 0; i < n; ++i) {
    const auto c = flow_color(flow[3 * i] - pose_flow[3 * i], flow[3 * i + 1] - pose_flow[3 * i + 1], max_flow);
    f << points[3 * i] << ' ' << points[3 * i + 1] << ' ' << points[3 * i + 2] << ' ' << int(c[0]) << ' ' << int(c[1])
      << ' ' << int(c[2]) << '\n';
  }
  io::write_file_atomically(path, f.str(), existing);
}

}  // namespace flow4d::eval
