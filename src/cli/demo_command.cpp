// `flow4d demo`, the README's first command: a generated 5-frame scene, the model on it, the profile.
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "flow4d/error.h"
#include "eval/evaluate_log.h"
#include "eval/render.h"
#include "io/output_path.h"
#include "io/h5log.h"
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
    const std::string png = (fs::path(out_dir) / "flow.png").string();
    io::check_output_path(png, force);  // before any work (the other outputs are checked where they are made)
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
    io.backend = backend_from_string(backend);
    if (io.untrained)
      std::printf("demo: no --weights given: running UNTRAINED pseudo-random weights, so the flow shows the engine "
                  "working, not Flow4D's accuracy\n");
    const int rc = run_infer(io, global);
    if (rc != 0) return rc;

    // Score it against the generated ground truth, next to the ego-motion-only baseline.
    const eval::Report model = eval::evaluate(io.output, scene);
    std::printf("\nmetrics of this run (%s weights):\n%s", io.untrained ? "untrained" : "given", model.table().c_str());
    const io::LogReader log(scene);
    const io::FrameData f = log.read(4, true), next = log.read(5);
    const std::vector<float> pf = eval::pose_flow(f, next);
    const io::FlowFrame pred = io::read_flow(io.output, f.timestamp);
    std::vector<uint8_t> mask(f.points());
    for (size_t i = 0; i < mask.size(); ++i) mask[i] = !f.ground_mask[i];
    eval::Report baseline;
    const eval::FrameInput pose_only{f.lidar, pf, f.flow, pf, f.flow_is_valid, f.flow_category_indices, mask};
    baseline.add(eval::three_way_frame(pose_only), eval::bucketed_frame(pose_only));
    baseline.finish();
    std::printf("\nthe pose-flow baseline on the same frame (ego motion only, what any model must beat):\n%s",
                baseline.table().c_str());
    io::write_png(png, eval::render_bev(f.lidar, pred.flow, f.flow, pf, mask, {}));
    std::printf("\ndemo: flow in %s, picture (ground truth | prediction | error) in %s, trace in %s\n", io.output.c_str(),
                png.c_str(), io.trace.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
