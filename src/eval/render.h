#pragma once
// Pictures of scene flow: a bird's-eye view of pc0 coloured by motion (Middlebury colour wheel: hue =
// direction, saturation = magnitude, zero = white) with ground truth | prediction | error panels, and
// coloured PLY point clouds for 3D viewers.
#include <array>
#include <cstdint>
#include <span>
#include <string>

#include "formats/png.h"

namespace flow4d::eval {

// Colour of a 2D motion (u forward, v left) scaled by `max_magnitude` (saturated at and beyond it).
std::array<uint8_t, 3> flow_color(double u, double v, double max_magnitude);
// Black (0) through red to yellow (>= max) for an error magnitude.
std::array<uint8_t, 3> error_color(double e, double max_error);

struct BevOptions {
  float range = 40.0f;     // metres around the ego vehicle, each way
  int pixels = 640;        // panel width and height
  float max_flow = 1.0f;   // m per frame at full saturation (10 m/s)
  float max_error = 0.5f;  // m, for the error panel
};

// Panels left to right: ground truth (if given), prediction, error (if ground truth given). Motion is shown
// relative to the ego motion (flow - pose_flow), so static points are white. `mask` hides points (ground).
io::Image render_bev(std::span<const float> points, std::span<const float> pred, std::span<const float> gt,
                     std::span<const float> pose_flow, std::span<const uint8_t> mask, const BevOptions& o);

// Pixel of a point in a panel (x forward is up, y left is left), or {-1, -1} outside.
std::array<int, 2> bev_pixel(float x, float y, const BevOptions& o);

void write_ply(const std::string& path, std::span<const float> points, std::span<const float> flow,
               std::span<const float> pose_flow, float max_flow, io::Existing existing);

}  // namespace flow4d::eval
