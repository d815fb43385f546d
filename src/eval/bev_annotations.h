#pragma once
// What makes a bird's-eye view readable on its own: panel titles, a colour-wheel legend of the motion
// colours, a metre scale bar and the ego vehicle's outline. Text uses a built-in 5 x 7 pixel font
// (capitals, digits and a few signs; other characters are drawn as blanks).
#include <string>

#include "eval/render.h"

namespace flow4d::eval {

// Text with its top-left corner at (x, y), each font pixel `scale` x `scale`, on a dark box.
void draw_text(io::Image& img, int x, int y, const std::string& text, int scale = 2);
// Annotations of one panel whose left edge is at `x0`: its title, the ego vehicle, a scale bar, and (for
// motion panels) the colour wheel with the speed at its rim, or (for the error panel) the error scale.
enum class PanelKind { Motion, Error };
void annotate_panel(io::Image& img, int x0, const std::string& title, PanelKind kind, const BevOptions& o);

}  // namespace flow4d::eval
