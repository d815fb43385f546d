#include "train/curves.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "eval/bev_annotations.h"

namespace flow4d::train {

namespace {

constexpr int kMargin = 40;  // left and bottom, for the axis values

void put(io::Image& img, int x, int y, const Curve& c) {
  if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
  uint8_t* p = img.at(x, y);
  p[0] = c.r, p[1] = c.g, p[2] = c.b;
}

void line(io::Image& img, int x0, int y0, int x1, int y1, const Curve& c) {
  const int n = std::max({std::abs(x1 - x0), std::abs(y1 - y0), 1});
  for (int i = 0; i <= n; ++i) put(img, x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, c);
}

std::string number(double v) {
  char s[32];
  std::snprintf(s, sizeof s, v >= 100 ? "%.0f" : v >= 1 ? "%.2f" : "%.3f", v);
  return s;
}

void draw_panel(io::Image& img, int x0, int width, const Panel& p) {
  double max_step = 1, max_value = 0;
  for (const Curve& c : p.curves)
    for (const CurvePoint& q : c.points)
      if (std::isfinite(q.value)) max_step = std::max(max_step, q.step), max_value = std::max(max_value, q.value);
  if (max_value <= 0) max_value = 1;
  const int left = x0 + kMargin, right = x0 + width - 10, top = 30, bottom = img.height - kMargin;
  const Curve axis{"", {}, 160, 160, 160};
  line(img, left, top, left, bottom, axis);
  line(img, left, bottom, right, bottom, axis);
  auto px = [&](double step) { return left + int(std::lround((right - left) * step / max_step)); };
  auto py = [&](double v) { return bottom - int(std::lround((bottom - top) * std::clamp(v / max_value, 0.0, 1.0))); };
  for (const Curve& c : p.curves) {
    for (size_t i = 0; i < c.points.size(); ++i) {
      const CurvePoint& q = c.points[i];
      if (!std::isfinite(q.value)) continue;
      if (i > 0 && std::isfinite(c.points[i - 1].value))
        line(img, px(c.points[i - 1].step), py(c.points[i - 1].value), px(q.step), py(q.value), c);
      if (c.points.size() < 64)
        line(img, px(q.step) - 2, py(q.value), px(q.step) + 2, py(q.value), c);  // sparse: mark each
    }
  }
  eval::draw_text(img, x0 + 6, 6, p.title, 2);
  eval::draw_text(img, x0 + 2, top - 4, number(max_value), 1);
  eval::draw_text(img, x0 + 2, bottom - 8, "0", 1);
  eval::draw_text(img, right - 60, bottom + 8, "STEP " + std::to_string(int64_t(max_step)), 1);
  int y = top + 4;
  for (const Curve& c : p.curves) {
    const int lx = right - 150;
    line(img, lx, y + 3, lx + 14, y + 3, c);
    eval::draw_text(img, lx + 18, y, c.name, 1);
    y += 12;
  }
}

}  // namespace

io::Image plot_curves(const std::vector<Panel>& panels, int panel_width, int height) {
  io::Image img(panel_width * int(std::max<size_t>(1, panels.size())), height, 16, 16, 24);
  for (size_t i = 0; i < panels.size(); ++i) draw_panel(img, int(i) * panel_width, panel_width, panels[i]);
  return img;
}

}  // namespace flow4d::train
