// `flow4d convert`: any input the engine reads (a directory of sweeps with its trajectory, or an .h5 log)
// as an OpenSceneFlow .h5 log, with the ground mask it was given or computed, so that `eval`, `render`
// and every OpenSceneFlow tool read converted data.
#include <cstdio>

#include "commands.h"
#include "input_options.h"
#include "flow4d/error.h"
#include "flow4d/ground.h"
#include "flow4d/opensceneflow.h"
#include "flow4d/output.h"

namespace flow4d::cli {

namespace {

struct ConvertOptions : InputOptions {
  std::string output;
  bool force = false;
};

int run_convert(const ConvertOptions& o) {
  if (o.input.empty() || o.output.empty()) throw Error("convert needs --input and --output");
  check_output_path(o.output, o.force, input_files(o));  // before reading any sweep
  const std::unique_ptr<FrameSource> source = open_frames(o);
  LogWriteOptions w{.ground = ground_mode(o), .force = o.force, .protect = input_files(o)};
  if (o.ground_z) w.ground_params.ground_z = float(*o.ground_z);
  const LogWriteSummary s = write_opensceneflow_log(*source, o.output, w);
  std::printf("convert: %zu frame(s), %zu points (%.1f%% ground, %s) -> %s\n", s.frames, s.points,
              s.points ? 100.0 * double(s.ground_points) / double(s.points) : 0.0, o.ground.c_str(), o.output.c_str());
  if (s.frame_names != "as given") std::printf("convert: frames named by %s\n", s.frame_names.c_str());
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
