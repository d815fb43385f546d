// `flow4d render`: a bird's-eye PNG (and PLY) of one frame's flow (flow4d/render.h: render_frame).
#include <cstdio>

#include "commands.h"
#include "flow4d/render.h"

namespace flow4d::cli {

Action add_render_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("render", "Bird's-eye-view PNG (and PLY) of a frame's flow");
  static std::string log, png;
  static RenderOptions o;
  sub->add_option("--result", o.result, "--pred is a log: the flow is its dataset of this name (infer --into-log)");
  sub->add_option("--log", log, "the input log (points, poses, ground truth if any)")->required();
  sub->add_option("--pred", o.prediction, "flow file written by flow4d infer (default: ground truth only)");
  sub->add_option("--frame", o.frame, "timestamp or index of the frame (default: the first)");
  sub->add_option("--png", png, "output PNG")->required();
  sub->add_option("--ply", o.ply, "also write a coloured PLY point cloud of the prediction");
  sub->add_option("--range", o.range, "metres shown around the ego vehicle")->capture_default_str();
  sub->add_option("--pixels", o.pixels, "panel size")->capture_default_str();
  sub->add_option("--max-flow", o.max_flow, "m per frame at full colour")->capture_default_str();
  sub->add_flag("--force", o.force, "replace an existing --png / --ply file");
  return [] {
    const RenderSummary r = render_frame(log, png, o);
    std::printf("render: frame %s, %zu points -> %s (%dx%d%s)\n", r.timestamp.c_str(), r.points, png.c_str(), r.width,
                r.height, r.compared ? ": ground truth | prediction | error" : "");
    return 0;
  };
}

}  // namespace flow4d::cli
