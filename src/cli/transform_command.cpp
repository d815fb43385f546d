// `flow4d transform`: a log seen through the training augmentation, for asking what a model takes its
// cues from (a model that reads motion from the sweeps moves a mirrored scene's cars the mirrored way).
#include <cstdio>

#include "commands.h"
#include "flow4d/transform.h"

namespace flow4d::cli {

Action add_transform_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand(
      "transform",
      "Write a log turned about z, mirrored (y -> -y) and/or backwards in time: points, flow and poses "
      "alike, as training augments; its ground truth, ground and evaluation masks stay valid");
  static std::string input, out;
  static TransformOptions o;
  sub->add_option("--input", input, "OpenSceneFlow .h5 log")->required();
  sub->add_option("--out", out,
                  "the transformed log (datasets other than points, poses, ground truth and masks are not "
                  "carried)")
      ->required();
  sub->add_option("--yaw", o.yaw_degrees, "turn every frame's points and flow about z by this many degrees")
      ->check(CLI::Range(-360.0, 360.0));
  sub->add_flag("--mirror", o.mirror, "then mirror them (y -> -y): traffic drives on the other side of the road");
  sub->add_flag(
      "--reverse", o.reverse,
      "frames in reverse order (timestamps kept ascending), the flow of each towards the next exact from each "
      "body's rigid motion: a model that reads the order of the sweeps moves every object the reversed way; "
      "needs instance ids (flow_instance_id)");
  sub->add_flag("--force", o.force, "replace an existing --out file");
  return [] {
    const size_t frames = transform_log(input, out, o);
    std::printf("transform: %zu frames, yaw %g degrees%s%s -> %s\n", frames, o.yaw_degrees,
                o.mirror ? ", mirrored" : "", o.reverse ? ", reversed in time" : "", out.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
