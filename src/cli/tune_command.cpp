// `flow4d tune`: measures every conv variant on this device (model/conv_tuning.h) and writes the fastest per
// conv shape to the device's tuning file, which every later run on the device reads.
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "flow4d/error.h"
#include "formats/h5log.h"
#include "model/conv_tuning.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "vk/context.h"
#include "api/runtime_environment.h"

namespace flow4d::cli {

namespace {

struct TuneOptions {
  std::string input, scale = "av2", out, weights, block = "STDB-P";
  uint32_t frames = 5, target = 0;
  int repeats = 2;
  std::vector<std::string> variants;  // names; empty: every variant
};

// The variants --variants names, each once (an unknown name is an error listing the known ones).
std::vector<ops::ConvVariant> named_variants(const std::vector<std::string>& names) {
  std::vector<ops::ConvVariant> out;
  for (const std::string& name : names) {
    ops::ConvVariant v;
    try {
      v = ops::conv_variant_from_name(name);
    } catch (const Error&) {
      std::string known;
      for (const ops::ConvVariant& k : ops::conv_variants()) known += (known.empty() ? "" : " ") + k.name();
      throw Error("tune: --variants: '" + name + "' is not a conv variant; they are: " + known);
    }
    if (std::find(out.begin(), out.end(), v) == out.end()) out.push_back(v);
  }
  return out;
}

// What is timed: every variant when none is named, else the device's default (every choice is measured
// against it) and the named ones.
std::vector<ops::ConvVariant> variants_to_time(const std::vector<ops::ConvVariant>& named, const ops::ConvVariant& fallback) {
  if (named.empty()) return ops::conv_variants();
  std::vector<ops::ConvVariant> out = {fallback};
  for (const ops::ConvVariant& v : named)
    if (!(v == fallback)) out.push_back(v);
  return out;
}

// The window the variants are timed on: frames of the given log ending at target + 1, or of a generated
// scene (AV2-scale by default: the shapes a real sensor gives).
std::vector<io::FrameData> tuning_frames(const TuneOptions& o, uint32_t num_frames) {
  std::vector<io::FrameData> log;
  if (o.input.empty()) {
    synth::SceneOptions s = o.scale == "tiny" ? synth::SceneOptions::tiny() : synth::SceneOptions::av2();
    s.frames = int(num_frames) + 1;
    log = synth::make_scene(s);
  } else {
    const io::LogReader r(o.input);
    for (size_t i = 0; i < r.frames().size(); ++i) log.push_back(r.read(i));
  }
  const size_t target = o.input.empty() ? num_frames - 1 : o.target;
  if (target + 1 >= log.size())
    throw Error("tune: --target " + std::to_string(target) + " needs a successor; the log has " + std::to_string(log.size()) + " frames");
  std::vector<io::FrameData> window;
  for (size_t i : model::window_indices(target, num_frames, log.size())) window.push_back(log[i]);
  return window;
}

int run_tune(const TuneOptions& o, const GlobalOptions& global) {
  if (o.repeats < 1) throw Error("tune: --repeats must be at least 1");
  const std::vector<ops::ConvVariant> named = named_variants(o.variants);  // refused before any work
  model::ModelConfig cfg;
  cfg.voxels.frames = o.frames;
  cfg.block = o.block;
  const model::Flow4DGraph graph = o.weights.empty() ? model::untrained_graph(cfg, 1) : model::load_graph(o.weights);
  const std::vector<io::FrameData> window = tuning_frames(o, graph.config.num_frames());
  const model::ModelInput input = model::prepare_input(io::model_frames(window), graph.config);

  vk::Context ctx(vk::ContextOptions{.device = global.device, .runtime = api::runtime_options_from_environment()});
  const std::string path = o.out.empty() ? model::default_tuning_path(ctx) : o.out;
  const std::string device = model::device_key(ctx);
  // Shapes measured before (on other inputs) are kept and those measured now replaced; a tuning file of
  // another device or build is started afresh; any other file is not ours to replace.
  const ops::ConvVariant fallback = ops::default_conv_variant(ctx);
  model::ConvTuning tuning(fallback);
  if (std::filesystem::exists(path)) {
    if (!model::ConvTuning::is_tuning_file(path))
      throw Error("tune: '" + path + "' exists and is not a flow4d tuning file; not replacing it");
    try {
      tuning = model::ConvTuning::load(path, device, fallback);
    } catch (const Error& e) {
      std::fprintf(stderr, "tune: starting afresh: %s\n", e.what());
    }
  }
  const std::vector<ops::ConvVariant> variants = variants_to_time(named, fallback);
  std::printf("tune: %zu conv variants x %d run(s) of %zu convs on %s\n", variants.size(), o.repeats, graph.steps.size(),
              ctx.info().name.c_str());
  const auto report = [&](const ops::ConvVariant& v, double ms) {
    std::printf("  %-10s 4D network %10.2f ms%s\n", v.name().c_str(), ms, v == fallback ? "  (default)" : "");
    std::fflush(stdout);
  };
  const model::TuneResult r = model::tune_convs(ctx, graph, input, o.repeats, report, variants);
  std::printf("end to end (4D network, fastest of %d): default %.2f ms, fastest per shape %.2f ms, %s everywhere %.2f ms -> %s\n",
              o.repeats, r.default_ms, r.per_shape_ms, r.uniform.name().c_str(), r.uniform_ms, r.chosen.c_str());
  for (const auto& [shape, v] : r.per_shape.choices()) {
    const ops::ConvVariant kept = r.tuning.choices().count(shape) ? r.tuning.choices().at(shape) : fallback;
    tuning.choose_key(shape, kept);
    std::printf("  %-24s fastest alone %-9s kept %s\n", shape.c_str(), v.name().c_str(), kept.name().c_str());
  }
  tuning.save(path, device);
  std::printf("tune: %zu shape classes measured (%zu not on the default variant), %zu in %s\n", r.per_shape.size(),
              r.tuning.non_default(), tuning.size(), path.c_str());
  return 0;
}

}  // namespace

Action add_tune_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("tune", "Measure the conv variants on this device and keep the fastest per conv shape");
  static TuneOptions o;
  auto* input = sub->add_option("--input", o.input, "time on this OpenSceneFlow log (default: a generated scene)");
  sub->add_option("--target", o.target, "--input: the target frame (pc0) of the window")->capture_default_str()->needs(input);
  sub->add_option("--scale", o.scale, "generated scene: av2 (about 100 k points per frame) or tiny")
      ->check(CLI::IsMember({"av2", "tiny"}))
      ->excludes(input)
      ->capture_default_str();
  sub->add_option("--weights", o.weights, "time this model's layout (default: the released one, --frames, --block)");
  sub->add_option("--frames", o.frames, "frames of the model timed")->check(CLI::Range(2, 10))->capture_default_str();
  sub->add_option("--block", o.block, "block type of the model timed")->capture_default_str();
  sub->add_option("--repeats", o.repeats, "runs per variant (each conv keeps its fastest)")->capture_default_str();
  sub->add_option("--out", o.out, "tuning file (default: FLOW4D_TUNING, else ~/.cache/flow4d/tuning-<device>.json)");
  sub->add_option("--variants", o.variants,
                  "time only these variants (comma-separated names, e.g. r8c32w64o,r32c16w64o; the device's default is "
                  "always timed): a shorter search where compiling every variant takes long (lavapipe: about 35 min for all)")
      ->delimiter(',');
  return [&global] { return run_tune(o, global); };
}

}  // namespace flow4d::cli
