// `flow4d transform`: a log seen through the training augmentation, for asking what a model takes its
// cues from (a model that reads motion from the sweeps moves a mirrored scene's cars the mirrored way).
#include <cmath>
#include <cstdio>
#include <numbers>

#include "cli/commands.h"
#include "flow4d/error.h"
#include "formats/h5log.h"
#include "io/output_path.h"
#include "synth/lidar_scene.h"
#include "train/sample.h"
#include "train/time_reversal.h"

namespace flow4d::cli {

Action add_transform_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand(
      "transform", "Write a log turned about z, mirrored (y -> -y) and/or backwards in time: points, flow and poses "
                   "alike, as training augments; its ground truth, ground and evaluation masks stay valid");
  static std::string input, out;
  static double yaw_degrees = 0;
  static bool mirror = false, reverse = false, force = false;
  sub->add_option("--input", input, "OpenSceneFlow .h5 log")->required();
  sub->add_option("--out", out, "the transformed log (datasets other than points, poses, ground truth and masks are not "
                                "carried)")->required();
  sub->add_option("--yaw", yaw_degrees, "turn every frame's points and flow about z by this many degrees")
      ->check(CLI::Range(-360.0, 360.0));
  sub->add_flag("--mirror", mirror, "then mirror them (y -> -y): traffic drives on the other side of the road");
  sub->add_flag("--reverse", reverse,
                "frames in reverse order (timestamps kept ascending), the flow of each towards the next exact from each "
                "body's rigid motion: a model that reads the order of the sweeps moves every object the reversed way; "
                "needs instance ids (flow_instance_id)");
  sub->add_flag("--force", force, "replace an existing --out file");
  return [] {
    // CLI11's range check lets NaN through (every comparison with it is false).
    if (!std::isfinite(yaw_degrees)) throw Error("transform: --yaw must be a finite number of degrees");
    if (yaw_degrees == 0 && !mirror && !reverse)
      throw Error("transform: nothing to do; give --yaw DEGREES, --mirror and/or --reverse");
    io::check_output_path(out, force, {input});
    const train::Augmentation a{yaw_degrees * std::numbers::pi / 180.0, mirror};
    const io::LogReader log(input);
    train::LogFrames read{input, {}};
    for (size_t i = 0; i < log.frames().size(); ++i) read.frames.push_back(log.read(i, true));
    std::vector<io::FrameData> frames = reverse ? train::reversed_log(read) : std::move(read.frames);
    for (io::FrameData& f : frames) f = train::augment_frame(f, a);
    synth::write_log(out, frames, force);
    std::printf("transform: %zu frames, yaw %g degrees%s%s -> %s\n", frames.size(), yaw_degrees, mirror ? ", mirrored" : "",
                reverse ? ", reversed in time" : "", out.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
