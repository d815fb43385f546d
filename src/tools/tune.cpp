// flow4d::tune: every conv variant timed on this device (model/conv_tuning.h), the fastest per conv shape
// merged into the device's tuning file.
#include "flow4d/tune.h"

#include <algorithm>
#include <filesystem>

#include "api/runtime_environment.h"
#include "flow4d/error.h"
#include "io/output_path.h"
#include "formats/h5log.h"
#include "model/conv_tuning.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "vk/context.h"

namespace flow4d {

namespace {

// The variants named, each once (an unknown name is an error listing the known ones).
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
std::vector<ops::ConvVariant> variants_to_time(const std::vector<ops::ConvVariant>& named,
                                               const ops::ConvVariant& fallback) {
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
    throw Error("tune: --target " + std::to_string(target) + " needs a successor; the log has " +
                std::to_string(log.size()) + " frames");
  std::vector<io::FrameData> window;
  for (size_t i : model::window_indices(target, num_frames, log.size())) window.push_back(log[i]);
  return window;
}

// The tuning the new choices merge into: the file's own where it is this device's and build's, else a
// fresh one (said through `note`); a file at the path that is no tuning file is not ours to replace.
model::ConvTuning existing_tuning(const std::string& path, const std::string& device, const ops::ConvVariant& fallback,
                                  const std::function<void(const std::string&)>& note) {
  model::ConvTuning tuning(fallback);
  if (!std::filesystem::exists(path)) return tuning;
  if (!model::ConvTuning::is_tuning_file(path))
    throw Error("tune: '" + path + "' exists and is not a flow4d tuning file; not replacing it");
  try {
    tuning = model::ConvTuning::load(path, device, fallback);
  } catch (const Error& e) {
    if (note) note(std::string("starting afresh: ") + e.what());
  }
  return tuning;
}

}  // namespace

TuneReport tune(const TuneOptions& o, const TuneProgressFn& progress,
                const std::function<void(const std::string&)>& note) {
  if (o.repeats < 1) throw Error("tune: --repeats must be at least 1");
  if (o.frames < 2 || o.frames > 10) throw Error("tune: frames must be 2 .. 10, not " + std::to_string(o.frames));
  if (o.scale != "av2" && o.scale != "tiny") throw Error("tune: scale must be av2 or tiny, not '" + o.scale + "'");
  const std::vector<ops::ConvVariant> named = named_variants(o.variants);  // refused before any work
  // The tuning file is merged into and replaced (it is a cache), but never one of the inputs.
  if (!o.out.empty()) io::check_output_path(o.out, true, {o.input, o.weights});
  model::ModelConfig cfg;
  cfg.voxels.frames = o.frames;
  cfg.block = o.block;
  const model::ModelGraph graph = o.weights.empty() ? model::untrained_graph(cfg, 1) : model::load_graph(o.weights);
  const std::vector<io::FrameData> window = tuning_frames(o, graph.config.num_frames());
  const model::ModelInput input = model::prepare_input(io::model_frames(window), graph.config);

  vk::Context ctx(vk::ContextOptions{.device = o.device, .runtime = api::runtime_options_from_environment()});
  TuneReport report;
  report.device = ctx.info().name;
  report.path = o.out.empty() ? model::default_tuning_path(ctx) : o.out;
  const std::string device = model::device_key(ctx);
  const ops::ConvVariant fallback = ops::default_conv_variant(ctx);
  report.fallback = fallback.name();
  model::ConvTuning tuning = existing_tuning(report.path, device, fallback, note);
  const std::vector<ops::ConvVariant> variants = variants_to_time(named, fallback);
  if (note)
    note(std::to_string(variants.size()) + " conv variants x " + std::to_string(o.repeats) + " run(s) of " +
         std::to_string(graph.steps.size()) + " convs on " + report.device);
  const auto heard = [&](const ops::ConvVariant& v, double ms) {
    if (progress) progress(v.name(), ms, v == fallback);
  };
  const model::TuneResult r = model::tune_convs(ctx, graph, input, o.repeats, heard, variants);
  report.default_ms = r.default_ms;
  report.per_shape_ms = r.per_shape_ms;
  report.uniform_ms = r.uniform_ms;
  report.uniform = r.uniform.name();
  report.chosen = r.chosen;
  // Shapes measured before (on other inputs) are kept and those measured now replaced.
  for (const auto& [shape, v] : r.per_shape.choices()) {
    const ops::ConvVariant kept = r.tuning.choices().count(shape) ? r.tuning.choices().at(shape) : fallback;
    tuning.choose_key(shape, kept);
    report.shapes.push_back({shape, v.name(), kept.name()});
  }
  tuning.save(report.path, device);
  report.measured = r.per_shape.size();
  report.not_default = r.tuning.non_default();
  report.in_file = tuning.size();
  return report;
}

}  // namespace flow4d
