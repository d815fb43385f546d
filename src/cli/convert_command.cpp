// `flow4d convert`: any input the engine reads (a directory of sweeps with its trajectory, or an .h5 log)
// as an OpenSceneFlow .h5 log, with the ground mask it was given or computed, so that `eval`, `render`
// and every OpenSceneFlow tool read converted data.
#include <cstdio>

#include "cli/commands.h"
#include "cli/input_options.h"
#include "flow4d/error.h"
#include "flow4d/ground.h"
#include "io/output_path.h"
#include "synth/lidar_scene.h"

namespace flow4d::cli {

namespace {

struct ConvertOptions : InputOptions {
  std::string output;
  bool force = false;
};

int run_convert(const ConvertOptions& o) {
  if (o.input.empty() || o.output.empty()) throw Error("convert needs --input and --output");
  io::check_output_path(o.output, o.force, {o.input});
  const std::unique_ptr<FrameSource> source = open_frames(o);
  GroundParams gp;
  if (o.ground_z) gp.ground_z = float(*o.ground_z);
  std::vector<io::FrameData> frames;
  size_t ground = 0, points = 0;
  for (size_t i = 0; i < source->size(); ++i) {
    Frame f = source->read(i);
    io::FrameData d;
    d.timestamp = f.timestamp;
    d.pose = f.pose;
    d.ground_mask = ground_mode(o) == GroundMode::Auto ? segment_ground(f.points, gp) : f.ground;
    d.ground_mask.resize(f.size(), 0);  // --ground none, or an input without a mask: no ground points
    d.lidar = std::move(f.points);
    for (uint8_t g : d.ground_mask) ground += g != 0;
    points += d.points();
    frames.push_back(std::move(d));
  }
  synth::write_log(o.output, frames, o.force);  // whole or not at all
  std::printf("convert: %zu frame(s), %zu points (%.1f%% ground, %s) -> %s\n", frames.size(), points,
              points ? 100.0 * double(ground) / double(points) : 0.0, o.ground.c_str(), o.output.c_str());
  return 0;
}

}  // namespace

Action add_convert_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("convert", "Write a directory of sweeps (or any log) as an OpenSceneFlow .h5 log");
  static ConvertOptions o;
  add_input_options(sub, o);
  sub->add_option("--output", o.output, "the .h5 log to write")->required();
  sub->add_flag("--force", o.force, "replace an existing output");
  return [] { return run_convert(o); };
}

}  // namespace flow4d::cli
