// `flow4d infer`: scene flow for every frame of an OpenSceneFlow .h5 log, on Vulkan or the CPU reference.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "cli/commands.h"
#include "flow4d/error.h"
#include "io/h5log.h"
#include "io/output_path.h"
#include "model/pipeline.h"
#include "model/weights.h"

namespace flow4d::cli {

namespace {

// Progress on stderr, only where a person is watching (a terminal), only for runs of several frames.
class Progress {
 public:
  explicit Progress(size_t total) : total_(total), on_(total > 1 && isatty(2)) {}
  void step(size_t done, const std::string& what) {
    if (!on_) return;
    const int width = 30, filled = int(width * done / total_);
    std::fprintf(stderr, "\r[%.*s%*s] %zu/%zu %s   ", filled, "==============================", width - filled, "", done,
                 total_, what.c_str());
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
    if (t.find_first_not_of("0123456789") != std::string::npos) throw Error("--frames '" + s + "' is not a:b");
    return size_t(std::stoull(t));
  };
  size_t a = num(s.substr(0, colon), 0), b = colon == std::string::npos ? a + 1 : num(s.substr(colon + 1), limit);
  b = std::min(b, limit);
  if (a >= b) throw Error("--frames '" + s + "' selects no frame with a successor (targets 0.." + std::to_string(limit) + ")");
  return {a, b};
}

}  // namespace

InferOptions::InferOptions() = default;

int run_infer(const InferOptions& o, const GlobalOptions& global) {
  const auto t_start = std::chrono::steady_clock::now();
  // Weights first: a bad weights file fails before any work.
  ref::Flow4DGraph graph;
  const bool baseline = o.baseline == "pose";
  if (!o.baseline.empty() && !baseline) throw Error("--baseline '" + o.baseline + "' is unknown (pose)");
  if (baseline) {
    ref::ModelConfig cfg;
    cfg.voxels.frames = 2;
    graph = model::untrained_graph(cfg, 1);  // only its frame count is used: no model runs
    std::fprintf(stderr, "flow4d: pose-flow baseline: every point gets the ego-motion flow, no model runs\n");
  } else if (o.untrained) {
    ref::ModelConfig cfg;
    cfg.voxels.frames = o.num_frames ? o.num_frames : 5;
    graph = model::untrained_graph(cfg, o.seed);
    std::fprintf(stderr, "flow4d: using UNTRAINED pseudo-random weights (seed %u): the flow is not meaningful\n", o.seed);
  } else {
    if (o.weights.empty()) throw Error("--weights is required (or --untrained for pseudo-random weights, --baseline pose for no model)");
    graph = model::load_graph(o.weights);
    if (o.num_frames && o.num_frames != graph.config.num_frames())
      throw Error("weights '" + o.weights + "' are for " + std::to_string(graph.config.num_frames()) +
                  " frames, --num-frames asked for " + std::to_string(o.num_frames));
  }
  const uint32_t F = graph.config.num_frames();

  io::LogReader log(o.input);
  const size_t total = log.frames().size();
  if (total < 2) throw Error("input log '" + o.input + "' has " + std::to_string(total) + " frame(s); scene flow needs at least 2");
  const auto [first, last] = parse_range(o.frames, total - 1);

  std::string out_path = o.output;
  if (out_path.empty()) out_path = std::filesystem::path(o.input).stem().string() + "_flow4d.h5";
  if (!o.trace.empty()) io::check_output_path(o.trace, o.force, {o.input, out_path});
  io::FlowWriter writer(out_path, o.force, o.input);

  if (o.check && o.backend == model::Backend::Cpu)
    std::fprintf(stderr, "flow4d: warning: --check compares Vulkan against the CPU; with --backend cpu there is nothing to compare\n");
  std::unique_ptr<vk::Context> ctx;
  if (!baseline && (o.backend == model::Backend::Vulkan || o.check)) ctx = std::make_unique<vk::Context>(vk::ContextOptions{.device = global.device});
  std::unique_ptr<model::Executor> exec;
  if (!baseline) exec = std::make_unique<model::Executor>(graph, o.backend, ctx.get());
  std::unique_ptr<model::Executor> cpu;
  if (!baseline && o.check && o.backend == model::Backend::Vulkan) cpu = std::make_unique<model::Executor>(graph, model::Backend::Cpu, nullptr);
  if (!baseline)
    std::fprintf(stderr, "flow4d: %zu frame(s), %u-frame model, backend %s%s\n", last - first, F,
                 o.backend == model::Backend::Vulkan ? ctx->info().name.c_str() : "cpu", o.check ? ", checking against the CPU" : "");

  model::Profile profile;
  Progress progress(last - first);
  double worst_flow_diff = 0;
  bool check_failed = false;
  std::map<size_t, io::FrameData> cache;  // consecutive windows share all frames but one: read each once
  for (size_t target = first; target < last; ++target) {
    const auto window = model::window_indices(target, F, total);
    const auto t_read = std::chrono::steady_clock::now();
    for (auto it = cache.begin(); it != cache.end();) it = it->first < window.front() ? cache.erase(it) : std::next(it);
    std::vector<const io::FrameData*> data;
    for (size_t i : window) {
      auto it = cache.find(i);
      if (it == cache.end()) it = cache.emplace(i, log.read(i)).first;
      data.push_back(&it->second);
    }
    profile.add_host(model::kStageTransfer, "read input", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_read).count());
    std::vector<ref::LogFrame> frames;
    for (const io::FrameData* d : data) {
      if (d->points() > o.max_points)
        throw Error("frame " + d->timestamp + " has " + std::to_string(d->points()) + " points, more than --max-points " +
                    std::to_string(o.max_points));
      frames.push_back({d->lidar, d->ground_mask, d->pose});
    }
    const io::FrameData& pc0 = *data[data.size() - 2];
    size_t not_finite = 0;
    for (float v : pc0.lidar) not_finite += !std::isfinite(v);
    if (not_finite) std::fprintf(stderr, "flow4d: warning: frame %s has non-finite coordinates; those points get NaN flow\n", pc0.timestamp.c_str());

    const ref::ModelInput in = ref::prepare_input(frames, graph.config);
    ref::ModelOutput out;
    if (baseline) out.pc0_site.assign(in.pc0_kept.size(), -1);
    else out = exec->run(in, o.check, &profile);
    if (!baseline && out.sites == 0) std::fprintf(stderr, "flow4d: warning: no point of frame %s's window is inside the model's range; flow is ego motion only\n", pc0.timestamp.c_str());
    const ref::SceneFlow flow = ref::compose_flow(pc0.lidar, in, out);
    if (cpu) {
      const ref::ModelOutput ref_out = cpu->run(in, true);
      const ref::SceneFlow ref_flow = ref::compose_flow(pc0.lidar, in, ref_out);
      const double d = model::max_abs_diff(flow.flow, ref_flow.flow);
      worst_flow_diff = std::max(worst_flow_diff, d);
      check_failed |= !(d <= o.check_tolerance);
      if (target == first) {
        std::printf("check: Vulkan against CPU, frame %s (%u sites)\n", pc0.timestamp.c_str(), out.sites);
        std::printf("  %-44s %10s %12s %12s\n", "layer", "values", "max |diff|", "max rel");
        for (const auto& l : model::compare_layers(graph, out, ref_out))
          std::printf("  %-44s %10zu %12.3g %12.3g\n", l.name.c_str(), l.values, l.max_abs, l.max_rel);
      }
      std::printf("check: frame %s final flow max |diff| %.3g m\n", pc0.timestamp.c_str(), d);
    }
    const auto t0 = std::chrono::steady_clock::now();
    writer.write(pc0.timestamp, flow.flow, flow.is_dynamic);
    profile.add_host(model::kStageTransfer, "write output", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    progress.step(target - first + 1, pc0.timestamp);
  }
  if (ctx && ctx->validation_enabled() && ctx->validation_errors() > 0)
    throw Error(std::to_string(ctx->validation_errors()) + " Vulkan validation error(s) during the run (see above)");
  writer.commit();
  std::fprintf(stderr, "flow4d: wrote %zu frame(s) to %s (%.1f s)\n", last - first, out_path.c_str(),
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
  if (o.profile && baseline) std::fprintf(stderr, "flow4d: --profile: the pose baseline runs no model, so there is nothing to profile\n");
  else if (o.profile) std::printf("%s", profile.table().c_str());
  if (!o.trace.empty()) {
    profile.write_trace(o.trace);
    std::fprintf(stderr, "flow4d: trace written to %s (open in chrome://tracing or ui.perfetto.dev)\n", o.trace.c_str());
  }
  if (cpu) {
    std::printf("check: %s (largest final flow difference %.3g m, tolerance %.3g m)\n", check_failed ? "FAIL" : "PASS",
                worst_flow_diff, o.check_tolerance);
    if (check_failed) return 3;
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
  sub->add_option("--input", o.input, "OpenSceneFlow .h5 log")->required();
  sub->add_option("--output", o.output, "output .h5 (default: <input name>_flow4d.h5 here)");
  sub->add_option("--frames", o.frames, "target frames a:b (indices into the log, b exclusive; default all with a successor)");
  sub->add_option("--num-frames", o.num_frames, "frames the model takes (must match the weights)");
  static std::string backend = "vulkan";
  sub->add_option("--backend", backend, "vulkan or cpu (the CPU reference executor)")
      ->check(CLI::IsMember({"vulkan", "cpu"}))
      ->capture_default_str()
      ->each([](const std::string& b) { o.backend = b == "cpu" ? model::Backend::Cpu : model::Backend::Vulkan; });
  sub->add_flag("--check", o.check, "also run the CPU reference and print the largest difference per layer");
  sub->add_option("--check-tolerance", o.check_tolerance, "largest final flow difference --check accepts, m")->capture_default_str();
  sub->add_flag("--profile", o.profile, "print time per stage and per layer, and peak device memory");
  sub->add_option("--trace", o.trace, "write a Chrome trace (chrome://tracing, Perfetto) of the GPU work (--force replaces it too)");
  sub->add_option("--max-points", o.max_points, "refuse frames with more points than this")->capture_default_str();
  sub->add_flag("--force", o.force, "replace an existing output file (and --trace file)");
  return [&global] { return run_infer(o, global); };
}

}  // namespace flow4d::cli
