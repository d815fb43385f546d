// flow4d::synthesize_log: generated scenes (src/synth/) in the public vocabulary.
#include "flow4d/synth.h"

#include <cmath>
#include <cstdio>

#include "flow4d/error.h"
#include "synth/lidar_scene.h"

namespace flow4d {

namespace {

void check_range(const char* what, double v, double lo, double hi) {
  if (v >= lo && v <= hi) return;
  char text[160];
  std::snprintf(text, sizeof text, "synth: %s must be in %g .. %g, not %g", what, lo, hi, v);
  throw Error(text);
}

}  // namespace

SynthSummary synthesize_log(const std::string& out, const SynthOptions& o) {
  check_range("frames", o.frames, 1, 1000);
  if (o.scale != "tiny" && o.scale != "av2") throw Error("synth: scale must be tiny or av2, not '" + o.scale + "'");
  check_range("beams", o.beams, 0, 1024);
  check_range("azimuth steps", o.azimuth_steps, 0, 100000);
  check_range("eval every", o.eval_every, 0, 1000);
  check_range("eval radius", o.eval_radius, 0, 1000);
  check_range("pedestrians", o.pedestrians, 0, 20);
  if (o.pedestrians != 1.0 && !o.variety) throw Error("synth: --pedestrians needs --variety");
  if (o.either_side && !o.variety) throw Error("synth: --either-side needs --variety");
  if (o.reversing_ego && !o.variety) throw Error("synth: --reversing-ego needs --variety");
  synth::SceneOptions s = o.scale == "av2" ? synth::SceneOptions::av2() : synth::SceneOptions::tiny();
  if (o.beams) s.beams = o.beams;  // a denser sensor, e.g. 128 beams x 8000 steps for about 1 M points per sweep
  if (o.azimuth_steps) s.azimuth_steps = o.azimuth_steps;
  s.frames = o.frames;
  s.seed = o.seed;
  s.variety = o.variety;
  s.pedestrian_scale = o.pedestrians;
  s.either_side = o.either_side;
  s.reversing_ego = o.reversing_ego;
  auto frames = synth::make_scene(s);
  if (o.eval_every) synth::add_eval_masks(frames, o.eval_every, o.eval_radius);
  synth::write_log(out, frames, o.force);
  SynthSummary summary{frames.size(), 0};
  for (const auto& f : frames) summary.points += f.points();
  return summary;
}

}  // namespace flow4d
