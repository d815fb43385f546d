// `flow4d demo`, the README's first command: a generated scene drawn like the shipped weights' training
// data (a held-out seed), the model on it, the profile, and its metrics next to the pose-flow baseline.
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "train/shipped_weights.h"
#include "flow4d/error.h"
#include "eval/evaluate_log.h"
#include "eval/render.h"
#include "io/output_path.h"
#include "formats/h5log.h"
#include "synth/lidar_scene.h"
#include "api/runtime_environment.h"

namespace flow4d::cli {

Action add_demo_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("demo", "Generate a LiDAR scene, run Flow4D on it and show where the time goes");
  static std::string out_dir = "flow4d_demo", weights, backend = "vulkan";
  static uint32_t seed = 1000100;  // validation and test seeds start at 1000000; the shipped weights trained on 1-2100
  static uint32_t model_frames = 2;
  static bool force = false, check = false, untrained = false;
  sub->add_option("--out-dir", out_dir, "where the scene, the flow and the trace are written")->capture_default_str();
  sub->add_option("--weights", weights, "weights to run (default: the shipped ones, trained on generated scenes)");
  sub->add_flag("--untrained", untrained, "run untrained pseudo-random weights instead of the shipped ones")->excludes("--weights");
  sub->add_option("--frames", model_frames, "which shipped weights: the 2-frame model, or the 5-frame one (the paper's)")
      ->check(CLI::IsMember({2u, 5u}))
      ->excludes("--weights")
      ->capture_default_str();
  sub->add_option("--seed", seed, "scene seed (a held-out seed by default)")->capture_default_str();
  sub->add_option("--backend", backend, "one of the library's backends (vulkan, cpu, pose)")
      ->check(CLI::IsMember(backend_names()))
      ->capture_default_str();
  sub->add_flag("--check", check, "also run the CPU reference and compare");
  sub->add_flag("--force", force, "replace files of an earlier demo in --out-dir");
  return [&global] {
    namespace fs = std::filesystem;
    fs::create_directories(out_dir);
    const std::string scene = (fs::path(out_dir) / "scene.h5").string();
    const std::string png = (fs::path(out_dir) / "flow.png").string();
    io::check_output_path(png, force);  // before any work (the other outputs are checked where they are made)
    const std::string model_weights = weights.empty() && !untrained ? train::shipped_weights_path(model_frames, api::runtime_options_from_environment().weights_dir) : weights;
    const auto frames = synth::make_scene(train::shipped_scene(seed, 6));  // five frames of history for the last target
    synth::write_log(scene, frames, force);
    std::printf("demo: generated %zu frames (%zu points in the first) -> %s\n", frames.size(), frames[0].points(), scene.c_str());
    InferOptions io;
    io.input = scene;
    io.output = (fs::path(out_dir) / "flow.h5").string();
    io.trace = (fs::path(out_dir) / "trace.json").string();
    io.weights = model_weights;
    io.untrained = untrained;
    io.seed = 1;
    io.frames = "4:5";  // the first frame with a full five-frame window
    io.profile = true;
    io.check = check;
    io.force = force;
    io.backend = backend_from_string(backend);
    if (io.untrained)
      std::printf("demo: --untrained: running pseudo-random weights, so the flow shows the engine working, not "
                  "Flow4D's accuracy\n");
    else if (weights.empty())
      std::printf("demo: the shipped weights %s, %s\n", model_weights.c_str(), train::shipped_weights(model_frames).trained_on);
    const int rc = run_infer(io, global);
    if (rc != 0) return rc;

    // Score it against the generated ground truth, next to the ego-motion-only baseline.
    const eval::Report model = eval::evaluate(io.output, scene);
    std::printf("\nmetrics of this run (%s weights):\n%s", io.untrained ? "untrained" : weights.empty() ? "shipped" : "given", model.table().c_str());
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
