// `flow4d tune`: every conv variant measured on this device and the fastest per conv shape kept in the
// device's tuning file, which every later run on the device reads (flow4d/tune.h).
#include <cstdio>

#include "commands.h"
#include "flow4d/tune.h"

namespace flow4d::cli {

Action add_tune_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub =
      app.add_subcommand("tune", "Measure the conv variants on this device and keep the fastest per conv shape");
  static TuneOptions o;
  auto* input = sub->add_option("--input", o.input, "time on this OpenSceneFlow log (default: a generated scene)");
  sub->add_option("--target", o.target, "--input: the target frame (pc0) of the window")
      ->capture_default_str()
      ->needs(input);
  sub->add_option("--scale", o.scale, "generated scene: av2 (about 100 k points per frame) or tiny")
      ->check(CLI::IsMember({"av2", "tiny"}))
      ->excludes(input)
      ->capture_default_str();
  sub->add_option("--weights", o.weights, "time this model's layout (default: the released one, --frames, --block)");
  sub->add_option("--frames", o.frames, "frames of the model timed")->check(CLI::Range(2, 10))->capture_default_str();
  sub->add_option("--block", o.block, "block type of the model timed")->capture_default_str();
  sub->add_option("--repeats", o.repeats, "runs per variant (each conv keeps its fastest)")->capture_default_str();
  sub->add_option("--out", o.out, "tuning file (default: FLOW4D_TUNING, else ~/.cache/flow4d/tuning-<device>.json)");
  sub->add_option(
         "--variants", o.variants,
         "time only these variants (comma-separated names, e.g. r8c32w64o,r32c16w64o; the device's default is "
         "always timed): a shorter search where compiling every variant takes long (lavapipe: about 35 min for all)")
      ->delimiter(',');
  return [&global] {
    if (o.device.empty()) o.device = global.device;
    const auto heard = [](const std::string& variant, double ms, bool is_default) {
      std::printf("  %-10s 4D network %10.2f ms%s\n", variant.c_str(), ms, is_default ? "  (default)" : "");
      std::fflush(stdout);
    };
    const TuneReport r = tune(o, heard, [](const std::string& note) { std::printf("tune: %s\n", note.c_str()); });
    std::printf(
        "end to end (4D network, fastest of %d): default %.2f ms, fastest per shape %.2f ms, %s everywhere %.2f ms -> "
        "%s\n",
        o.repeats, r.default_ms, r.per_shape_ms, r.uniform.c_str(), r.uniform_ms, r.chosen.c_str());
    for (const TuneShape& s : r.shapes)
      std::printf("  %-24s fastest alone %-9s kept %s\n", s.shape.c_str(), s.fastest.c_str(), s.kept.c_str());
    std::printf("tune: %zu shape classes measured (%zu not on the default variant), %zu in %s\n", r.measured,
                r.not_default, r.in_file, r.path.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
