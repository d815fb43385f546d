#include "eval/bev_annotations.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>

namespace flow4d::eval {

namespace {

// 5 x 7 glyphs, one string of 7 rows of 5 pixels each ('#' lit).
const std::map<char, const char*>& font() {
  static const std::map<char, const char*> f = {
      {'A', ".###.#...##...#######...##...##...#"}, {'B', "####.#...##...#####.#...##...#####."},
      {'C', ".###.#...##....#....#....#...#.###."}, {'D', "####.#...##...##...##...##...#####."},
      {'E', "######....#....####.#....#....#####"}, {'F', "######....#....####.#....#....#...."},
      {'G', ".###.#...##....#.####...##...#.####"}, {'H', "#...##...##...#######...##...##...#"},
      {'I', ".###...#....#....#....#....#...###."}, {'J', "..###...#....#....#.#..#.#..#..##.."},
      {'K', "#...##..#.#.#..##...#.#..#..#.#...#"}, {'L', "#....#....#....#....#....#....#####"},
      {'M', "#...###.###.#.##.#.##...##...##...#"}, {'N', "#...###..##.#.##..###...##...##...#"},
      {'O', ".###.#...##...##...##...##...#.###."}, {'P', "####.#...##...#####.#....#....#...."},
      {'Q', ".###.#...##...##...##.#.##..#..##.#"}, {'R', "####.#...##...#####.#.#..#..#.#...#"},
      {'S', ".####.....#.....###.....#.....####."}, {'T', "#####..#....#....#....#....#....#.."},
      {'U', "#...##...##...##...##...##...#.###."}, {'V', "#...##...##...##...##...#.#.#...#.."},
      {'W', "#...##...##...##.#.##.#.##.#.#.#.#."}, {'X', "#...##...#.#.#...#...#.#.#...##...#"},
      {'Y', "#...##...#.#.#...#....#....#....#.."}, {'Z', "#####....#...#...#...#...#....#####"},
      {'0', ".###.#...##..###.#.###..##...#.###."}, {'1', "..#...##....#....#....#....#...###."},
      {'2', ".###.#...#....#...#...#...#...#####"}, {'3', "#####...#...#.....#.....##...#.###."},
      {'4', "...#...##..#.#.#..#.#####...#....#."}, {'5', "######....####.....#....##...#.###."},
      {'6', "..##..#...#....####.#...##...#.###."}, {'7', "#####....#...#...#...#....#....#..."},
      {'8', ".###.#...##...#.###.#...##...#.###."}, {'9', ".###.#...##...#.####....#...#..##.."},
      {'.', "..............................##..."}, {'/', "....#....#...#...#...#...#....#...."},
      {'-', "................###................"}, {':', "......##..........##..............."},
      {'(', "...#...#...#....#....#.....#.....#."}, {')', ".#.....#.....#....#....#...#...#..."},
  };
  return f;
}

void set(io::Image& img, int x, int y, std::array<uint8_t, 3> c) {
  if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
  uint8_t* p = img.at(x, y);
  p[0] = c[0], p[1] = c[1], p[2] = c[2];
}

void rect(io::Image& img, int x0, int y0, int x1, int y1, std::array<uint8_t, 3> c, bool fill) {
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x)
      if (fill || x == x0 || x == x1 || y == y0 || y == y1) set(img, x, y, c);
}

// The Middlebury wheel as a disc: the colour of each direction at each fraction of `max_flow`.
void wheel(io::Image& img, int cx, int cy, int r, float max_flow) {
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx) {
      if (dx * dx + dy * dy > r * r) continue;
      // Up in the picture is forward (u), left is left (v).
      set(img, cx + dx, cy + dy, flow_color(-double(dy) / r * max_flow, -double(dx) / r * max_flow, max_flow));
    }
}

}  // namespace

void draw_text(io::Image& img, int x, int y, const std::string& text, int scale) {
  const int w = int(text.size()) * 6 * scale + scale, h = 9 * scale;
  rect(img, x - scale, y - scale, x + w - scale, y + h - 2 * scale, {0, 0, 0}, true);
  for (size_t k = 0; k < text.size(); ++k) {
    const auto it = font().find(char(std::toupper(static_cast<unsigned char>(text[k]))));
    if (it == font().end()) continue;
    for (int row = 0; row < 7; ++row)
      for (int col = 0; col < 5; ++col) {
        const size_t at = size_t(row * 5 + col);
        if (at >= std::char_traits<char>::length(it->second) || it->second[at] != '#') continue;
        for (int sy = 0; sy < scale; ++sy)
          for (int sx = 0; sx < scale; ++sx)
            set(img, x + int(k) * 6 * scale + col * scale + sx, y + row * scale + sy, {255, 255, 255});
      }
  }
}

void annotate_panel(io::Image& img, int x0, const std::string& title, PanelKind kind, const BevOptions& o) {
  const int s = std::max(1, o.pixels / 320);  // font scale: 2 on the default 640-pixel panels
  draw_text(img, x0 + 4 * s, 4 * s, title, s);
  // The ego vehicle: about 4.8 m x 2 m around the rear-axle origin, its front edge brighter.
  const auto a = bev_pixel(3.8f, 1.0f, o), b = bev_pixel(-1.0f, -1.0f, o);
  if (a[0] >= 0 && b[0] >= 0) {
    rect(img, x0 + a[0], a[1], x0 + b[0], b[1], {150, 150, 150}, false);
    rect(img, x0 + a[0], a[1], x0 + b[0], a[1], {255, 255, 255}, true);
  }
  // A scale bar of 10 m (or the range, if smaller) in the bottom-left corner.
  const float metres = std::min(10.0f, o.range);
  const int bar = int(std::lround(metres * o.pixels / (2 * o.range))), y = o.pixels - 8 * s;
  rect(img, x0 + 6 * s, y, x0 + 6 * s + bar, y + s, {255, 255, 255}, true);
  char label[32];
  std::snprintf(label, sizeof label, "%g M", double(metres));
  draw_text(img, x0 + 6 * s, y - 11 * s, label, s);
  const int r = std::max(8, o.pixels / 14), cx = x0 + o.pixels - r - 6 * s, cy = o.pixels - r - 16 * s;
  if (kind == PanelKind::Motion) {
    wheel(img, cx, cy, r, o.max_flow);
    std::snprintf(label, sizeof label, "%g M/S", double(o.max_flow) * 10);  // 10 Hz sweeps
    draw_text(img, cx - int(std::strlen(label)) * 3 * s, cy + r + 4 * s, label, s);
    return;
  }
  const int ex = cx - 8 * s;        // the label is wider than the wheel
  for (int k = 0; k <= 2 * r; ++k)  // the error colours, black to yellow
    rect(img, ex - r + k, cy - s * 2, ex - r + k, cy + s * 2,
         error_color(double(k) / (2 * r) * o.max_error, o.max_error), true);
  std::snprintf(label, sizeof label, "0 - %g M", double(o.max_error));
  draw_text(img, ex - int(std::strlen(label)) * 3 * s, cy + 5 * s, label, s);
}

}  // namespace flow4d::eval
