#include "host_ref/ground_segmentation.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>
#include <numbers>

#include "flow4d/error.h"
#include "host_ref/voxelize.h"

namespace flow4d::ref {

namespace {

// b.x * p.y - b.y * p.x, each operation rounded to float32 (the shader marks them precise).
float cross(const float* b, float x, float y) {
  const float u = b[0] * y;
  const float v = b[1] * x;
  return u - v;
}

struct LineFit {
  double m = 0, b = 0, rms = 0;
};

// Least squares z = m r + b through the points (one point: flat through it).
LineFit fit(const std::vector<std::pair<double, double>>& pts) {
  const double n = double(pts.size());
  double sr = 0, sz = 0, srr = 0, srz = 0;
  for (const auto& [r, z] : pts) sr += r, sz += z, srr += r * r, srz += r * z;
  LineFit f;
  const double den = n * srr - sr * sr;
  f.m = pts.size() < 2 || den <= 0 ? 0 : (n * srz - sr * sz) / den;
  f.b = (sz - f.m * sr) / n;
  double e = 0;
  for (const auto& [r, z] : pts) e += (z - f.m * r - f.b) * (z - f.m * r - f.b);
  f.rms = std::sqrt(e / n);
  return f;
}

struct GroundLine {
  double m, b;
  int first, last;  // bins
};

// The ground lines of one segment, walking its bins outwards.
std::vector<GroundLine> segment_lines(std::span<const uint32_t> lowest, const GroundParams& p) {
  std::vector<GroundLine> lines;
  std::vector<std::pair<double, double>> pts;
  int first = -1, last = -1;
  auto close = [&] {
    if (pts.empty()) return;
    const LineFit f = fit(pts);
    const double r0 = pts.front().first, start = f.m * r0 + f.b;
    const double expected = lines.empty() ? p.ground_z : lines.back().m * r0 + lines.back().b;
    const double tolerance = lines.empty() ? p.max_start_offset : p.max_step;
    if (std::abs(f.m) <= p.max_slope && std::abs(start - expected) <= tolerance)
      lines.push_back({f.m, f.b, first, last});
    pts.clear();
  };
  for (int k = 0; k < int(lowest.size()); ++k) {
    if (lowest[k] == kEmptyBin) {
      if (!pts.empty() && (k - last) * double(p.bin_size) > p.max_gap) close();
      continue;
    }
    const double r = (k + 0.5) * double(p.bin_size), z = double(from_ordered_key(lowest[k]));
    if (!pts.empty()) {
      pts.emplace_back(r, z);
      const LineFit f = fit(pts);
      if (std::abs(f.m) <= p.max_slope && f.rms <= p.max_fit_error) {
        last = k;
        continue;
      }
      pts.pop_back();
      close();
    }
    pts.emplace_back(r, z);
    first = last = k;
  }
  close();
  return lines;
}

// The limits of check_params. The grids are dense and every call walks all of them whatever the number of
// points: a range bin costs 8 bytes on the host (its lowest point, its limit) and as many on a GPU, a
// refinement cell 12 (its lowest point, its band) and a 3 x 3 median. At the limits that is 32 MiB of bins
// and 48 MiB of cells, about 0.2 s on one core; the defaults use 86,400 bins (48 times fewer), 240 per
// segment (34 times fewer) and 14,400 cells (291 times fewer).
constexpr double kMaxLength = 1e4;         // m, any length: no LiDAR sees 10 km
constexpr double kMaxBins = 8192;          // range bins per segment: the fits walk them once per line
constexpr double kMaxPolarBins = 1 << 22;  // segments x range bins
constexpr double kMaxCells = 1 << 22;      // refinement cells, cells() x cells() (2048 per side)

std::string num(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

std::string count(double v) {
  char text[32];
  std::snprintf(text, sizeof text, v < 1e15 ? "%.0f" : "%g", v);
  return text;
}

[[noreturn]] void refuse(const std::string& why) { throw Error("ground segmentation: " + why); }

// A length in metres: finite, at most kMaxLength, and > 0 where it is a size (0 would make no grid).
void check_length(const char* name, float v, bool size, const char* meaning) {
  if (std::isfinite(v) && v <= kMaxLength && (size ? v > 0 : v >= 0)) return;
  refuse(std::string(name) + " " + num(v) + " m must be " + (size ? "> 0" : ">= 0") + " and at most " +
         num(kMaxLength) + " m (" + meaning + ")");
}

// The grids the sizes imply, counted as GroundParams::bins() and cells() count them (float32) but before
// they convert to uint32, which is undefined out of range.
void check_grids(const GroundParams& p) {
  const std::string range = " over max_range " + num(p.max_range) + " m";
  const double bins = std::ceil(p.max_range / p.bin_size);
  if (bins > kMaxBins)
    refuse("bin_size " + num(p.bin_size) + " m" + range + " makes " + count(bins) + " range bins per segment (limit " +
           count(kMaxBins) + "): raise bin_size or lower max_range");
  if (bins * p.segments > kMaxPolarBins)
    refuse("segments " + std::to_string(p.segments) + " x " + count(bins) + " range bins (bin_size " + num(p.bin_size) +
           " m" + range + ") make " + count(bins * p.segments) + " bins (limit " + count(kMaxPolarBins) +
           "): lower segments, raise bin_size or lower max_range");
  if (p.refine_cell == 0) return;
  const double cells = std::ceil(2 * p.max_range / p.refine_cell);
  if (cells * cells > kMaxCells)
    refuse("refine_cell " + num(p.refine_cell) + " m" + range + " makes " + count(cells) + " x " + count(cells) +
           " cells (limit " + count(kMaxCells) +
           ", 2048 x 2048): raise refine_cell, lower max_range, or set refine_cell = 0 to turn the refinement off");
}

}  // namespace

void check_params(const GroundParams& p) {
  if (p.segments < 3 || p.segments > 4096)
    refuse("segments " + std::to_string(p.segments) + " must be 3 .. 4096 (angular segments; default 360)");
  check_length("max_range", p.max_range, true, "points farther out are never ground; default 120");
  check_length("bin_size", p.bin_size, true, "the width of a range bin; default 0.5");
  if (p.bin_size > p.max_range)
    refuse("bin_size " + num(p.bin_size) + " m is wider than max_range " + num(p.max_range) +
           " m: lower bin_size (default 0.5)");
  if (!std::isfinite(p.ground_z) || std::abs(p.ground_z) > kMaxLength)
    refuse("ground_z " + num(p.ground_z) + " m must be finite and within +-" + num(kMaxLength) +
           " m (the ground's height at the origin: -1.73 for a roof sensor's frame, 0 for a vehicle frame)");
  check_length("max_start_offset", p.max_start_offset, false, "default 0.8");
  if (!std::isfinite(p.max_slope) || p.max_slope < 0)
    refuse("max_slope " + num(p.max_slope) + " must be a finite |dz/dr| >= 0 (default 0.1)");
  check_length("max_fit_error", p.max_fit_error, false, "default 0.1");
  check_length("max_step", p.max_step, false, "default 0.3");
  check_length("max_gap", p.max_gap, false, "default 3");
  check_length("threshold", p.threshold, false, "the height above the ground line still ground; default 0.2");
  if (p.refine_cell != 0)
    check_length("refine_cell", p.refine_cell, true, "the refinement's cell; 0 turns it off; default 2");
  check_length("refine_band", p.refine_band, false, "default 0.3");
  check_grids(p);
}

std::vector<float> segment_boundaries(const GroundParams& p) {
  check_params(p);
  std::vector<float> b;
  for (uint32_t j = 0; j < p.segments; ++j) {
    const double a = -std::numbers::pi + 2 * std::numbers::pi * j / p.segments;
    b.push_back(float(std::cos(a)));
    b.push_back(float(std::sin(a)));
  }
  return b;
}

uint32_t ordered_key(float z) {
  uint32_t u;
  std::memcpy(&u, &z, 4);
  return (u >> 31) ? ~u : (u | 0x80000000u);
}

float from_ordered_key(uint32_t key) {
  const uint32_t u = (key >> 31) ? (key & 0x7fffffffu) : ~key;
  float z;
  std::memcpy(&z, &u, 4);
  return z;
}

int32_t ground_bin(float x, float y, const GroundParams& p, std::span<const float> boundaries) {
  if (!std::isfinite(x) || !std::isfinite(y)) return -1;
  const float xx = x * x;
  const float yy = y * y;
  const float r2 = xx + yy;
  const float top = float(p.bins()) * p.bin_size;
  if (r2 == 0.0f || !(r2 < top * top)) return -1;
  // A first guess from any square root, then exact comparisons with the bin edges.
  int32_t k = std::clamp(int32_t(std::sqrt(double(r2)) / p.bin_size), 0, int32_t(p.bins()) - 1);
  for (int it = 0; it < 4 && k > 0; ++it) {
    const float lo = float(k) * p.bin_size;
    if (lo * lo <= r2) break;
    --k;
  }
  for (int it = 0; it < 4 && k + 1 < int32_t(p.bins()); ++it) {
    const float hi = float(k + 1) * p.bin_size;
    if (r2 < hi * hi) break;
    ++k;
  }
  // Segment j holds the directions from boundary j (inclusive) to boundary j + 1.
  const int32_t M = int32_t(p.segments);
  int32_t j = int32_t(std::floor((std::atan2(double(y), double(x)) + std::numbers::pi) / (2 * std::numbers::pi) * M));
  j = ((j % M) + M) % M;
  for (int it = 0; it < 4 && cross(&boundaries[2 * j], x, y) < 0.0f; ++it) j = (j + M - 1) % M;
  for (int it = 0; it < 4 && cross(&boundaries[2 * ((j + 1) % M)], x, y) >= 0.0f; ++it) j = (j + 1) % M;
  return j * int32_t(p.bins()) + k;
}

GroundBins ground_bins(std::span<const float> xyz, const GroundParams& p) {
  const std::vector<float> boundaries = segment_boundaries(p);
  GroundBins g;
  g.lowest.assign(size_t(p.segments) * p.bins(), kEmptyBin);
  for (size_t i = 0; i < xyz.size() / 3; ++i) {
    const int32_t b = std::isfinite(xyz[3 * i + 2]) ? ground_bin(xyz[3 * i], xyz[3 * i + 1], p, boundaries) : -1;
    g.bin_of_point.push_back(b);
    if (b >= 0) g.lowest[b] = std::min(g.lowest[b], ordered_key(xyz[3 * i + 2]));
  }
  return g;
}

std::vector<float> ground_limits(std::span<const uint32_t> lowest, const GroundParams& p) {
  const uint32_t N = p.bins();
  if (lowest.size() != size_t(p.segments) * N) throw Error("ground_limits: wrong number of bins");
  std::vector<float> limits(lowest.size(), -INFINITY);
  for (uint32_t s = 0; s < p.segments; ++s) {
    const std::vector<GroundLine> lines = segment_lines(lowest.subspan(size_t(s) * N, N), p);
    for (int k = 0; k < int(N); ++k) {
      const GroundLine* best = nullptr;
      double best_gap = p.max_gap;
      for (const GroundLine& l : lines) {
        const double gap = k < l.first  ? (l.first - k) * double(p.bin_size)
                           : k > l.last ? (k - l.last) * double(p.bin_size)
                                        : 0.0;
        if (gap <= best_gap) best = &l, best_gap = gap;
      }
      if (best) limits[size_t(s) * N + k] = float(best->m * ((k + 0.5) * double(p.bin_size)) + best->b + p.threshold);
    }
  }
  return limits;
}

std::vector<uint8_t> ground_labels(std::span<const float> xyz, std::span<const int32_t> bin_of_point,
                                   std::span<const float> limits) {
  std::vector<uint8_t> ground(bin_of_point.size(), 0);
  for (size_t i = 0; i < ground.size(); ++i) {
    const int32_t b = bin_of_point[i];
    ground[i] = b >= 0 && xyz[3 * i + 2] <= limits[b];
  }
  return ground;
}

int32_t refine_cell_of(float x, float y, const GroundParams& p) {
  const int64_t n = p.cells();
  const int64_t cx = voxel_cell(x, -p.max_range, p.refine_cell), cy = voxel_cell(y, -p.max_range, p.refine_cell);
  if (cx < 0 || cy < 0 || cx >= n || cy >= n) return -1;
  return int32_t(cx * n + cy);
}

std::vector<uint32_t> cell_lowest(std::span<const float> xyz, std::span<const uint8_t> labels, const GroundParams& p) {
  std::vector<uint32_t> lowest(size_t(p.cells()) * p.cells(), kEmptyBin);
  for (size_t i = 0; i < labels.size(); ++i) {
    if (!labels[i]) continue;
    const int32_t c = refine_cell_of(xyz[3 * i], xyz[3 * i + 1], p);
    if (c >= 0) lowest[c] = std::min(lowest[c], ordered_key(xyz[3 * i + 2]));
  }
  return lowest;
}

std::vector<float> cell_bands(std::span<const uint32_t> lowest, const GroundParams& p) {
  const int n = int(p.cells());
  std::vector<float> bands(2 * lowest.size(), NAN);
  std::vector<float> around;
  for (int cx = 0; cx < n; ++cx)
    for (int cy = 0; cy < n; ++cy) {
      around.clear();
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) {
          const int x = cx + dx, y = cy + dy;
          if (x >= 0 && y >= 0 && x < n && y < n && lowest[size_t(x) * n + y] != kEmptyBin)
            around.push_back(from_ordered_key(lowest[size_t(x) * n + y]));
        }
      if (around.empty()) continue;  // no ground point nearby: the labels stand
      std::sort(around.begin(), around.end());
      const size_t k = around.size();
      const double h = k % 2 ? around[k / 2] : (double(around[k / 2 - 1]) + around[k / 2]) / 2;
      bands[2 * (size_t(cx) * n + cy)] = float(h - p.refine_band);
      bands[2 * (size_t(cx) * n + cy) + 1] = float(h + p.refine_band);
    }
  return bands;
}

std::vector<uint8_t> refine_labels(std::span<const float> xyz, std::span<const uint8_t> labels,
                                   std::span<const float> bands, const GroundParams& p) {
  std::vector<uint8_t> out(labels.begin(), labels.end());
  for (size_t i = 0; i < out.size(); ++i) {
    const int32_t c = refine_cell_of(xyz[3 * i], xyz[3 * i + 1], p);
    const float z = xyz[3 * i + 2];
    if (c < 0 || std::isnan(bands[2 * size_t(c)]) || !std::isfinite(z)) continue;
    out[i] = z >= bands[2 * size_t(c)] && z <= bands[2 * size_t(c) + 1];
  }
  return out;
}

std::vector<uint8_t> segment_ground(std::span<const float> xyz, const GroundParams& p) {
  check_params(p);
  const GroundBins g = ground_bins(xyz, p);
  const std::vector<uint8_t> labels = ground_labels(xyz, g.bin_of_point, ground_limits(g.lowest, p));
  if (p.cells() == 0) return labels;
  return refine_labels(xyz, labels, cell_bands(cell_lowest(xyz, labels, p), p), p);
}

}  // namespace flow4d::ref
