// `flow4d synth`: a generated LiDAR log with ground-truth flow (flow4d/synth.h: synthesize_log).
#include <cstdio>

#include "commands.h"
#include "flow4d/synth.h"

namespace flow4d::cli {

Action add_synth_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("synth", "Generate a synthetic LiDAR log with ground-truth flow");
  static std::string out;
  static SynthOptions o;
  sub->add_option("--out", out, "output .h5 (OpenSceneFlow layout)")->required();
  sub->add_option("--frames", o.frames, "frames at 10 Hz")->capture_default_str()->check(CLI::Range(1, 1000));
  sub->add_option("--seed", o.seed, "scene seed")->capture_default_str();
  sub->add_option("--scale", o.scale, "tiny (tests) or av2 (about 100 k points per frame)")
      ->check(CLI::IsMember({"tiny", "av2"}))
      ->capture_default_str();
  sub->add_option("--beams", o.beams, "laser beams (default: the scale's)")->check(CLI::Range(1, 1024));
  sub->add_option("--azimuth-steps", o.azimuth_steps, "rays per beam and sweep (default: the scale's)")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--eval-every", o.eval_every,
                  "mark every k-th frame (with a successor) as evaluated, as a test split does: an eval_mask of "
                  "its points within --eval-radius")
      ->check(CLI::Range(1, 1000));
  sub->add_option("--eval-radius", o.eval_radius, "--eval-every: m from the sensor in x-y")
      ->capture_default_str()
      ->check(CLI::Range(0.0f, 1000.0f));
  sub->add_flag("--variety", o.variety,
                "a varied scene for training, drawn from --seed: ego 0-20 m/s (standing still too) with a gentle "
                "sway; cars 0-30 m/s (oncoming, crossing), box trucks, cyclists 3-8 m/s, pedestrians 0.5-2 m/s, "
                "some braking, accelerating or turning; parked cars, poles, trees; 2 cm range noise and dropped "
                "returns. --scale sets only the sensor. Convention: training seeds 1-999999, validation and test "
                "seeds from 1000000 (docs/own-data.md)");
  sub->add_option("--pedestrians", o.pedestrians,
                  "--variety: this many times the pedestrians (training data with more slow movers; 1 draws the "
                  "scene the seed always drew)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 20.0));
  sub->add_flag("--either-side", o.either_side,
                "--variety: traffic keeps to the right or to the left (drawn from the seed) and the road's layout "
                "does not say which, so the side of the road gives no direction of motion away");
  sub->add_flag("--reversing-ego", o.reversing_ego,
                "--variety: half the moving egos drive backwards (reverse gear), as in a log read backwards in "
                "time, so the ego's own motion does not tell which way time runs");
  sub->add_flag("--force", o.force, "replace an existing file");
  return [] {
    const SynthSummary s = synthesize_log(out, o);
    std::printf("synth: %zu frames, %zu points -> %s\n", s.frames, s.points, out.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
