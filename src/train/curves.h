#pragma once
// The learning curves of a training run as a PNG that reads on its own: the training loss (raw and a
// running mean) by step, and the validation metrics by step, each panel with its title and axis values.
#include <cstdint>
#include <string>
#include <vector>

#include "formats/png.h"

namespace flow4d::train {

struct CurvePoint {
  double step = 0, value = 0;
};
struct Curve {
  std::string name;
  std::vector<CurvePoint> points;
  uint8_t r = 255, g = 255, b = 255;
};

// Panels side by side; each has a title, and the curves in it share its axes (y from 0 to the largest
// value shown, x over the steps).
struct Panel {
  std::string title;
  std::vector<Curve> curves;
};
io::Image plot_curves(const std::vector<Panel>& panels, int panel_width = 480, int height = 320);

}  // namespace flow4d::train
