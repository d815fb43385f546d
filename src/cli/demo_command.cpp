// `flow4d demo`, the README's first command: a generated 5-frame scene, the model on it, the profile.
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "flow4d/error.h"
#include "synth/lidar_scene.h"

namespace flow4d::cli {

Action add_demo_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("demo", "Generate a LiDAR scene, run Flow4D on it and show where the time goes");
  static std::string out_dir = "flow4d_demo", weights, backend = "vulkan";
  static uint32_t seed = 1;
  static bool force = false, check = false;
  sub->add_option("--out-dir", out_dir, "where the scene, the flow and the trace are written")->capture_default_str();
  sub->add_option("--weights", weights, "converted checkpoint; without it, untrained pseudo-random weights");
  sub->add_option("--seed", seed, "scene seed")->capture_default_str();
  sub->add_option("--backend", backend, "vulkan or cpu")->check(CLI::IsMember({"vulkan", "cpu"}))->capture_default_str();
  sub->add_flag("--check", check, "also run the CPU reference and compare");
  sub->add_flag("--force", force, "replace files of an earlier demo in --out-dir");
  return [&global] {
    namespace fs = std::filesystem;
    fs::create_directories(out_dir);
    const std::string scene = (fs::path(out_dir) / "scene.h5").string();
    synth::SceneOptions o;
    o.frames = 6;  // five frames of history for the last target
    o.seed = seed;
    const auto frames = synth::make_scene(o);
    synth::write_log(scene, frames, force);
    std::printf("demo: generated %zu frames (%zu points in the first) -> %s\n", frames.size(), frames[0].points(), scene.c_str());
    InferOptions io;
    io.input = scene;
    io.output = (fs::path(out_dir) / "flow.h5").string();
    io.trace = (fs::path(out_dir) / "trace.json").string();
    io.weights = weights;
    io.untrained = weights.empty();
    io.seed = 1;
    io.frames = "4:5";  // the first frame with a full five-frame window
    io.profile = true;
    io.check = check;
    io.force = force;
    io.backend = backend == "cpu" ? model::Backend::Cpu : model::Backend::Vulkan;
    if (io.untrained)
      std::printf("demo: no --weights given: running UNTRAINED pseudo-random weights, so the flow shows the engine "
                  "working, not Flow4D's accuracy\n");
    const int rc = run_infer(io, global);
    if (rc == 0) std::printf("demo: flow in %s, trace in %s (open in ui.perfetto.dev)\n", io.output.c_str(), io.trace.c_str());
    return rc;
  };
}

}  // namespace flow4d::cli
