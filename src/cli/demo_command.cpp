// `flow4d demo`, the README's first command: a generated scene drawn like the shipped weights' training
// data (a held-out seed), the model on it, the profile, and its metrics next to the pose-flow baseline.
#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "flow4d/error.h"
#include "flow4d/metrics.h"
#include "flow4d/opensceneflow.h"
#include "flow4d/output.h"
#include "flow4d/render.h"
#include "flow4d/synth.h"
#include "flow4d/train.h"

namespace flow4d::cli {

Action add_demo_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("demo", "Generate a LiDAR scene, run Flow4D on it and show where the time goes");
  static std::string out_dir = "flow4d_demo", weights, backend = "vulkan", model = "flow4d";
  static uint32_t seed = 1000100;  // validation and test seeds start at 1000000; the shipped weights trained on 1-2100
  static uint32_t model_frames = 2;
  static bool force = false, check = false, untrained = false;
  sub->add_option("--out-dir", out_dir, "where the scene, the flow and the trace are written")->capture_default_str();
  sub->add_option("--weights", weights, "weights to run (default: the shipped ones, trained on generated scenes)");
  sub->add_flag("--untrained", untrained, "run untrained pseudo-random weights instead of the shipped ones")
      ->excludes("--weights");
  sub->add_option("--frames", model_frames,
                  "which shipped weights: the 2-frame model, or the 5-frame one (the paper's)")
      ->check(CLI::IsMember({2u, 5u}))
      ->excludes("--weights")
      ->capture_default_str();
  sub->add_option("--model", model, "which shipped weights: Flow4D's, or DeltaFlow's (2 frames)")
      ->check(CLI::IsMember({std::string("flow4d"), std::string("deltaflow")}))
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
    check_output_path(png, force, {weights});  // before any work (the other outputs are checked where they are made)
    const std::string model_weights =
        weights.empty() && !untrained ? shipped_weights_path(model_frames, model) : weights;
    SynthOptions drawn = shipped_scene(seed, 6);  // five frames of history for the last target
    drawn.force = force;
    const SynthSummary generated = synthesize_log(scene, drawn);
    OpenSceneFlowLog log(scene);
    std::printf("demo: generated %zu frames (%zu points in the first) -> %s\n", generated.frames, log.read(0).size(),
                scene.c_str());
    InferOptions io;
    io.input = scene;
    io.output = (fs::path(out_dir) / "flow.h5").string();
    io.trace = (fs::path(out_dir) / "trace.json").string();
    io.weights = model_weights;
    io.untrained = untrained;
    if (untrained) io.model = model;  // the shapes of --untrained weights (a file names its own model)
    io.seed = 1;
    io.frames = "4:5";  // the first frame with a full five-frame window
    io.profile = true;
    io.check = check;
    io.force = force;
    io.backend = backend_from_string(backend);
    if (io.untrained)
      std::printf(
          "demo: --untrained: running pseudo-random weights, so the flow shows the engine working, not "
          "Flow4D's accuracy\n");
    else if (weights.empty())
      std::printf("demo: the shipped weights %s, %s\n", model_weights.c_str(),
                  shipped_weights_provenance(model_frames, model).c_str());
    const int rc = run_infer(io, global);
    if (rc != 0) return rc;

    // Score it against the generated ground truth, next to the ego-motion-only baseline.
    const MetricsReport model = evaluate_flow_file(io.output, scene);
    std::printf("\nmetrics of this run (%s weights):\n%s",
                io.untrained      ? "untrained"
                : weights.empty() ? "shipped"
                                  : "given",
                model.table.c_str());
    const Frame f = log.read(4), next = log.read(5);
    const GroundTruth truth = log.read_truth(4);
    const std::vector<float> pf = pose_flow(f.points, f.pose, next.pose);
    std::vector<uint8_t> mask(f.size());
    for (size_t i = 0; i < mask.size(); ++i) mask[i] = !f.ground[i];
    const EvalFrame pose_only{f.points, pf, truth.flow, pf, truth.flow_is_valid, truth.flow_category_indices, mask};
    std::printf("\nthe pose-flow baseline on the same frame (ego motion only, what any model must beat):\n%s",
                evaluate_frames({&pose_only, 1}).table.c_str());
    render_frame(scene, png, {.prediction = io.output, .frame = "4", .force = true});  // png was checked above
    std::printf("\ndemo: flow in %s, picture (ground truth | prediction | error) in %s, trace in %s\n",
                io.output.c_str(), png.c_str(), io.trace.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
