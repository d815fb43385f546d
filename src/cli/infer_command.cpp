// `flow4d infer`: scene flow for every frame of an OpenSceneFlow .h5 log, on Vulkan or the CPU reference.
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "flow4d/error.h"
#include "flow4d/dataset.h"
#include "flow4d/engine.h"
#include "flow4d/log.h"
#include "flow4d/opensceneflow.h"
#include "flow4d/sweeps.h"
#include "input_options.h"
#include "flow4d/output.h"

namespace flow4d::cli {

namespace {

// Progress on stderr, only where a person is watching (a terminal), only for runs of several frames.
class Progress {
 public:
  explicit Progress(size_t total) : total_(total), on_(total > 1 && isatty(2)) {}
  void step(size_t done, const std::string& what) {
    if (!on_) return;
    const int width = 30, filled = int(width * done / total_);
    std::fprintf(stderr, "\r[%.*s%*s] %zu/%zu %s   ", filled, "==============================", width - filled, "",
                 done, total_, what.c_str());
    if (done == total_) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  size_t total_;
  bool on_;
};

// "a:b", "a:", ":b" or "a" over target frame indices; b exclusive.
std::pair<size_t, size_t> parse_range(const std::string& s, size_t limit) {
  if (s.empty()) return {0, limit};
  const auto colon = s.find(':');
  auto num = [&](const std::string& t, size_t fallback) -> size_t {
    if (t.empty()) return fallback;
    if (t.find_first_not_of("0123456789") != std::string::npos || t.size() > 15)
      throw Error("--frames '" + s + "' is not a:b (frame indices)");
    return size_t(std::stoull(t));
  };
  size_t a = num(s.substr(0, colon), 0), b = colon == std::string::npos ? a + 1 : num(s.substr(colon + 1), limit);
  b = std::min(b, limit);
  if (a >= b)
    throw Error("--frames '" + s + "' selects no frame with a successor (targets 0.." + std::to_string(limit) + ")");
  return {a, b};
}

}  // namespace

InferOptions::InferOptions() = default;

namespace {

// Weights first: a bad weights file fails before any work.
Model model_for(const InferOptions& o) {
  if (!o.baseline.empty() && o.baseline != "pose") throw Error("--baseline '" + o.baseline + "' is unknown (pose)");
  if (o.baseline == "pose") {
    std::fprintf(stderr, "flow4d: pose-flow baseline: every point gets the ego-motion flow, no model runs\n");
    return Model::untrained(2, 1);  // only its frame count is used
  }
  if (o.untrained) {
    std::fprintf(stderr, "flow4d: using UNTRAINED pseudo-random weights (seed %u): the flow is not meaningful\n",
                 o.seed);
    const uint32_t frames = o.num_frames ? o.num_frames : 5;
    if (o.model == "deltaflow") {
      if (!o.block.empty()) throw Error("--block chooses a Flow4D block type; DeltaFlow has none");
      return Model::untrained_deltaflow(frames, o.seed);
    }
    if (o.model != "flow4d") throw Error("--model '" + o.model + "' is unknown (flow4d, deltaflow)");
    return Model::untrained(frames, o.seed, o.block.empty() ? "STDB-P" : o.block);
  }
  if (o.model != "flow4d")
    throw Error("--model chooses the model of --untrained weights; a weights file names its own");
  if (!o.block.empty())
    throw Error("--block chooses the block type of --untrained weights; a weights file names its own");
  if (o.weights.empty())
    throw Error("--weights is required (or --untrained for pseudo-random weights, --baseline pose for no model)");
  Model m = Model::load(o.weights);
  if (o.num_frames && o.num_frames != m.info().frames)
    throw Error("weights '" + o.weights + "' are for " + std::to_string(m.info().frames) +
                " frames, --num-frames asked for " + std::to_string(o.num_frames));
  return m;
}

EngineOptions engine_options(const InferOptions& o, const GlobalOptions& global) {
  const bool baseline = o.baseline == "pose";
  EngineOptions eo{.backend = baseline ? Backend::PoseFlow : o.backend,
                   .device = global.device,
                   .check = o.check && !baseline,
                   .check_tolerance = o.check_tolerance,
                   .profile = o.profile || !o.trace.empty(),
                   .max_points = o.max_points,
                   .ground = ground_mode(o),
                   .precision = o.precision};
  if (o.ground_z) eo.ground_params.ground_z = float(*o.ground_z);
  return eo;
}

// An .h5 log gives an .h5 flow file (default <log>_flow4d.h5 here); a directory of sweeps gives a
// directory of .npy files beside it (default <dir>_flow4d), or an .h5 file when --output names one.
std::unique_ptr<FlowSink> open_sink(const InferOptions& o, const std::vector<std::string>& inputs,
                                    std::string& out_path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const bool sweeps = fs::is_directory(o.input, ec);
  const fs::path in = fs::path(o.input).lexically_normal();
  const std::string name =
      (in.has_filename() ? in : in.parent_path()).filename().replace_extension().string() + "_flow4d";
  out_path = o.output;
  if (!o.into_log.empty()) {
    if (sweeps) throw Error("--into-log needs an .h5 log as --input, not a directory of sweeps");
    if (o.in_place && !o.output.empty()) throw Error("--in-place writes into the input log; drop --output");
    if (out_path.empty() && !o.in_place) out_path = name + ".h5";
    if (o.in_place) out_path = o.input;
    return std::make_unique<LogResultSink>(o.input, out_path, o.into_log, o.in_place, o.force, inputs);
  }
  if (o.in_place) throw Error("--in-place applies only to --into-log");
  if (!sweeps || fs::path(o.output).extension() == ".h5") {
    if (out_path.empty()) out_path = name + ".h5";
    return std::make_unique<FlowFileSink>(out_path, o.force, inputs);
  }
  if (out_path.empty()) out_path = ((in.has_filename() ? in : in.parent_path()).parent_path() / name).string();
  return std::make_unique<NpyFlowSink>(out_path, o.force, inputs);
}

void print_check(const Prediction& p, bool first) {
  if (first) {
    std::printf("check: Vulkan against CPU, frame %s (%u sites)\n", p.timestamp.c_str(), p.sites);
    std::printf("  %-44s %10s %12s %12s\n", "layer", "values", "max |diff|", "max rel");
    for (const auto& l : p.check->layers)
      std::printf("  %-44s %10zu %12.3g %12.3g\n", l.layer.c_str(), l.values, l.max_abs, l.max_rel);
  }
  std::printf("check: frame %s final flow max |diff| %.3g m\n", p.timestamp.c_str(), p.check->flow_max_abs);
}

}  // namespace

namespace {

// --dataset DIR --out-dir OUT [--shard i/n]: every log of a directory, resumable, split over processes.
int run_dataset(const InferOptions& o, const GlobalOptions& global, const Model& model, const EngineOptions& eo) {
  DatasetOptions d{o.dataset, o.out_dir, 0, 1, o.force};
  if (!o.shard.empty()) parse_shard(o.shard, d.shard, d.shards);
  if (d.out_dir.empty()) throw Error("--dataset needs --out-dir");
  Engine engine(model, eo);
  std::fprintf(stderr, "flow4d: dataset %s, shard %u/%u, backend %s\n", d.dir.c_str(), d.shard, d.shards,
               engine.device_name().c_str());
  const DatasetSummary s = predict_dataset(engine, d, [](const std::string& log, const std::string& what) {
    std::fprintf(stderr, "flow4d: %s: %s\n", log.c_str(), what.c_str());
  });
  std::printf(
      "dataset: %zu log(s), %zu in shard %u/%u: %zu done, %zu skipped (already written), %zu failed; %zu frame(s) in "
      "%.1f s\n",
      s.logs, s.in_shard, d.shard, d.shards, s.done, s.skipped, s.failures.size(), s.frames, s.seconds);
  for (const auto& f : s.failures) std::printf("  failed: %s\n", f.c_str());
  (void)global;
  return s.failures.empty() ? 0 : 1;
}

}  // namespace

int run_infer(const InferOptions& o, const GlobalOptions& global) {
  const Model model = model_for(o);
  if (!o.dataset.empty()) {
    if (!o.input.empty() || !o.output.empty()) throw Error("--dataset replaces --input and --output (use --out-dir)");
    return run_dataset(o, global, model, engine_options(o, global));
  }
  if (o.input.empty()) throw Error("--input (a log or a directory of sweeps) or --dataset is required");
  const std::unique_ptr<FrameSource> source = open_frames(o);
  FrameSource& log = *source;
  const auto [first, last] = parse_range(o.frames, log.size() < 2 ? 1 : log.size() - 1);
  // Every file this run reads; no output may be one of them, --force or not.
  std::vector<std::string> inputs = input_files(o), files = log.files();
  inputs.insert(inputs.end(), files.begin(), files.end());
  if (!model.info().untrained) inputs.push_back(model.info().source);
  std::string out_path;
  if (!o.trace.empty()) check_output_path(o.trace, o.force, inputs);
  const std::unique_ptr<FlowSink> flow_sink = open_sink(o, inputs, out_path);
  FlowSink& sink = *flow_sink;
  if (!o.trace.empty() && std::filesystem::weakly_canonical(o.trace) == std::filesystem::weakly_canonical(out_path))
    throw Error("--trace and the output are the same file, '" + o.trace + "'");

  const bool baseline = o.baseline == "pose";
  if (o.check && o.backend == Backend::Cpu)
    std::fprintf(
        stderr,
        "flow4d: warning: --check compares Vulkan against the CPU; with --backend cpu there is nothing to compare\n");
  const EngineOptions eo = engine_options(o, global);
  Engine engine(model, eo);
  if (!baseline)
    std::fprintf(stderr, "flow4d: %zu frame(s), %u-frame model, backend %s%s\n", last - first, model.info().frames,
                 o.backend == Backend::Vulkan ? engine.device_name().c_str() : "cpu",
                 eo.check ? ", checking against the CPU" : "");

  Progress progress(last - first);
  const LogSummary summary =
      predict_log(engine, log, sink, {first, last}, [&](size_t done, size_t, const Prediction& p) {
        for (const auto& w : p.warnings) std::fprintf(stderr, "flow4d: warning: %s\n", w.c_str());
        if (p.check) print_check(p, done == 1);
        progress.step(done, p.timestamp);
        if (engine.validation_errors() > 0)
          throw Error(std::to_string(engine.validation_errors()) +
                      " Vulkan validation error(s) during the run (see above)");
      });
  std::fprintf(stderr, "flow4d: wrote %zu frame(s) to %s (%.1f s)\n", summary.frames, out_path.c_str(),
               summary.seconds);
  if (o.profile && baseline)
    std::fprintf(stderr, "flow4d: --profile: the pose baseline runs no model, so there is nothing to profile\n");
  else if (o.profile)
    std::printf("%s", engine.profile_table(o.profile_layers).c_str());
  if (!o.trace.empty()) {
    engine.write_trace(o.trace, o.force);
    std::fprintf(stderr, "flow4d: trace written to %s (open in chrome://tracing or ui.perfetto.dev)\n",
                 o.trace.c_str());
  }
  if (eo.check) {
    std::printf("check: %s (largest final flow difference %.3g m, tolerance %.3g m)\n",
                summary.check_passed ? "PASS" : "FAIL", summary.worst_check_diff, o.check_tolerance);
    if (!summary.check_passed) return 3;
  }
  return 0;
}

Action add_infer_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("infer", "Scene flow for the frames of an OpenSceneFlow .h5 log");
  static InferOptions o;
  sub->add_option("--weights", o.weights, "converted checkpoint (.safetensors, tools/convert_checkpoint.py)");
  sub->add_option("--baseline", o.baseline, "'pose': write ego-motion flow only (no weights, no model)");
  sub->add_flag("--untrained", o.untrained, "use deterministic pseudo-random weights instead (no meaningful flow)");
  sub->add_option("--seed", o.seed, "seed of --untrained weights")->capture_default_str();
  sub->add_option("--model", o.model, "model of --untrained weights: flow4d or deltaflow")->capture_default_str();
  sub->add_option("--block", o.block,
                  "block type of --untrained weights: STDB-P (the released model), STDB-B, STDB-D or Conv4D (the "
                  "paper's ablation); default STDB-P");
  add_input_options(sub, o);
  sub->add_option("--dataset", o.dataset,
                  "a directory of .h5 logs: each log's flow into --out-dir, skipping outputs that exist");
  sub->add_option("--out-dir", o.out_dir, "--dataset: where <log>_flow4d.h5 files go");
  sub->add_option("--shard", o.shard,
                  "--dataset: i/n, this process's share of the logs (sorted by name, every n-th from i)");
  sub->add_option("--output", o.output, "output .h5 (default: <input name>_flow4d.h5 here)");
  sub->add_option("--into-log", o.into_log,
                  "write the flow as dataset NAME inside each frame of a copy of the log (--output; OpenSceneFlow's "
                  "in-log results), not as a flow file");
  sub->add_flag("--in-place", o.in_place, "--into-log: add the results to the input log itself instead of a copy");
  sub->add_option("--frames", o.frames,
                  "target frames a:b (indices into the log, b exclusive; default all with a successor)");
  sub->add_option("--num-frames", o.num_frames, "frames the model takes (must match the weights)");
  static std::string backend = "vulkan";
  sub->add_option("--backend", backend,
                  "one of the library's backends: vulkan, cpu (the CPU executor) or pose (no network)")
      ->check(CLI::IsMember(backend_names()))
      ->capture_default_str()
      ->each([](const std::string& b) { o.backend = backend_from_string(b); });
  static std::string precision = "fp32";
  sub->add_option("--precision", precision,
                  "fp32, or fp16: the 4D network's weights and tensors stored as float16 (sums stay float32; Vulkan, "
                  "devices with 16-bit storage)")
      ->check(CLI::IsMember({"fp32", "fp16"}))
      ->capture_default_str()
      ->each([](const std::string& p) { o.precision = precision_from_string(p); });
  sub->add_flag("--check", o.check, "also run the CPU reference and print the largest difference per layer");
  sub->add_option("--check-tolerance", o.check_tolerance, "largest final flow difference --check accepts, m")
      ->capture_default_str();
  sub->add_flag("--profile", o.profile, "print time per stage and per layer, and peak device memory");
  sub->add_option("--profile-layers", o.profile_layers, "--profile: how many of the slowest layers to list")
      ->capture_default_str();
  sub->add_option("--trace", o.trace,
                  "write a Chrome trace (chrome://tracing, Perfetto) of the GPU work (--force replaces it too)");
  sub->add_option("--max-points", o.max_points, "refuse frames with more points than this")->capture_default_str();
  sub->add_flag("--force", o.force, "replace an existing output file (and --trace file)");
  return [&global] { return run_infer(o, global); };
}

}  // namespace flow4d::cli
