// `flow4d eval`, `flow4d render`, `flow4d synth`: scoring, pictures and generated logs.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "cli/commands.h"
#include "eval/evaluate_log.h"
#include "eval/render.h"
#include "flow4d/dataset.h"
#include "flow4d/error.h"
#include "formats/h5log.h"
#include "io/output_path.h"
#include "synth/lidar_scene.h"

namespace flow4d::cli {

namespace {

// --gt DIR: every .h5 log of DIR (sorted), each with the prediction `flow4d infer --dataset DIR --out-dir
// PRED` wrote for it. Otherwise the two lists, paired in order.
void pair_logs(std::vector<std::string>& preds, std::vector<std::string>& gts) {
  namespace fs = std::filesystem;
  if (gts.size() != 1 || !fs::is_directory(gts[0])) {
    if (preds.size() != gts.size())
      throw Error("eval: " + std::to_string(preds.size()) + " --pred file(s) for " + std::to_string(gts.size()) +
                  " --gt log(s): give one prediction per log, or --gt DIR --pred OUT_DIR");
    return;
  }
  if (preds.size() != 1 || !fs::is_directory(preds[0]))
    throw Error("eval: --gt is a directory, so --pred must be the --out-dir that infer --dataset wrote");
  const DatasetOptions d{gts[0], preds[0]};
  gts.clear();
  preds.clear();
  std::vector<std::string> names;
  try {
    names = shard_logs(d);  // names within the directory
  } catch (const Error&) {  // its message speaks of --dataset
    throw Error("eval: --gt '" + d.dir + "' holds no .h5 log");
  }
  for (const std::string& name : names) {
    const std::string log = (fs::path(d.dir) / name).string();
    gts.push_back(log);
    preds.push_back(dataset_output(d, log));
    if (!fs::exists(preds.back())) throw Error("eval: no prediction for " + log + " (expected " + preds.back() + ")");
  }
}

}  // namespace

Action add_eval_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("eval", "Score predicted flow against logs' ground truth (AV2 metrics)");
  static std::vector<std::string> preds, gts;
  static std::string json, result;
  static bool force = false, directions = false;
  sub->add_option("--pred", preds,
                  "flow file(s) written by flow4d infer (or logs holding in-log results: --result), one per --gt log; "
                  "with --gt DIR, the --out-dir of infer --dataset")->required();
  sub->add_option("--result", result, "--pred is a log: the flow is its dataset of this name in each frame (infer --into-log)");
  sub->add_option("--gt", gts, "OpenSceneFlow log(s) with ground truth, or a directory of them; several are scored as "
                               "one split (frame means over all their frames)")->required();
  sub->add_option("--json", json, "also write the metrics (and every bucket) as JSON");
  sub->add_flag("--force", force, "replace an existing --json file");
  sub->add_flag("--directions", directions,
                "also print, per class, the predicted motion's length and direction against the true motion's");
  return [] {
    pair_logs(preds, gts);
    if (!json.empty()) {
      io::check_output_path(json, force);
      for (const auto* list : {&preds, &gts})  // never written over, --force or not
        for (const std::string& in : *list) io::check_output_path(json, true, {in});
    }
    const eval::Report r = eval::evaluate_logs(preds, gts, result);
    if (gts.size() > 1) std::printf("%zu logs\n", gts.size());
    std::printf("%s", r.table().c_str());
    if (directions) std::printf("%s", r.directions_table().c_str());
    if (!json.empty()) {
      io::write_file_atomically(json, r.json() + "\n");
    }
    return 0;
  };
}

Action add_render_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("render", "Bird's-eye-view PNG (and PLY) of a frame's flow");
  static std::string pred, log, frame, png, ply, result;
  static bool force = false;
  static eval::BevOptions o;
  sub->add_option("--result", result, "--pred is a log: the flow is its dataset of this name (infer --into-log)");
  sub->add_option("--log", log, "the input log (points, poses, ground truth if any)")->required();
  sub->add_option("--pred", pred, "flow file written by flow4d infer (default: ground truth only)");
  sub->add_option("--frame", frame, "timestamp or index of the frame (default: the first)");
  sub->add_option("--png", png, "output PNG")->required();
  sub->add_option("--ply", ply, "also write a coloured PLY point cloud of the prediction");
  sub->add_option("--range", o.range, "metres shown around the ego vehicle")->capture_default_str();
  sub->add_option("--pixels", o.pixels, "panel size")->capture_default_str();
  sub->add_option("--max-flow", o.max_flow, "m per frame at full colour")->capture_default_str();
  sub->add_flag("--force", force, "replace an existing --png / --ply file");
  return [] {
    io::check_output_path(png, force, {log, pred});
    if (!ply.empty()) io::check_output_path(ply, force, {log, pred, png});
    io::LogReader reader(log);
    size_t index = 0;
    if (!frame.empty()) {
      const auto& fs = reader.frames();
      auto it = std::find(fs.begin(), fs.end(), frame);
      if (it != fs.end()) index = size_t(it - fs.begin());
      else if (frame.size() <= 15 && frame.find_first_not_of("0123456789") == std::string::npos && std::stoull(frame) < fs.size())
        index = std::stoull(frame);
      else throw Error("frame '" + frame + "' is neither a timestamp nor an index of " + log);
    }
    if (index + 1 >= reader.frames().size()) throw Error("frame " + std::to_string(index) + " has no next frame, so no flow");
    const io::FrameData f = reader.read(index, true), next = reader.read(index + 1);
    const std::vector<float> pf = eval::pose_flow(f, next);
    std::vector<float> flow = f.flow;
    if (!pred.empty()) flow = io::read_flow(pred, f.timestamp, result).flow;
    if (flow.empty()) throw Error("frame " + f.timestamp + " has no ground truth; pass --pred");
    if (flow.size() != f.lidar.size()) throw Error("the prediction does not match the frame's points");
    std::vector<uint8_t> mask(f.points(), 1);
    for (size_t i = 0; i < f.ground_mask.size(); ++i) mask[i] = !f.ground_mask[i];
    const bool both = !pred.empty() && !f.flow.empty();
    const io::Image img = eval::render_bev(f.lidar, flow, both ? std::span<const float>(f.flow) : std::span<const float>(), pf, mask, o);
    io::write_png(png, img);
    std::printf("render: frame %s, %zu points -> %s (%dx%d%s)\n", f.timestamp.c_str(), f.points(), png.c_str(), img.width,
                img.height, both ? ": ground truth | prediction | error" : "");
    if (!ply.empty()) eval::write_ply(ply, f.lidar, flow, pf, o.max_flow);
    return 0;
  };
}

Action add_synth_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("synth", "Generate a synthetic LiDAR log with ground-truth flow");
  static std::string out, scale = "tiny";
  static int frames = 5;
  static uint32_t seed = 1;
  static bool force = false, variety = false;
  static int beams = 0, azimuth_steps = 0, eval_every = 0;
  static float eval_radius = 50.0f;
  static double pedestrians = 1.0;
  sub->add_option("--out", out, "output .h5 (OpenSceneFlow layout)")->required();
  sub->add_option("--frames", frames, "frames at 10 Hz")->capture_default_str()->check(CLI::Range(1, 1000));
  sub->add_option("--seed", seed, "scene seed")->capture_default_str();
  sub->add_option("--scale", scale, "tiny (tests) or av2 (about 100 k points per frame)")
      ->check(CLI::IsMember({"tiny", "av2"}))->capture_default_str();
  sub->add_option("--beams", beams, "laser beams (default: the scale's)")->check(CLI::Range(1, 1024));
  sub->add_option("--azimuth-steps", azimuth_steps, "rays per beam and sweep (default: the scale's)")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--eval-every", eval_every,
                  "mark every k-th frame (with a successor) as evaluated, as a test split does: an eval_mask of "
                  "its points within --eval-radius")->check(CLI::Range(1, 1000));
  sub->add_option("--eval-radius", eval_radius, "--eval-every: m from the sensor in x-y")->capture_default_str()
      ->check(CLI::Range(0.0f, 1000.0f));
  sub->add_flag("--variety", variety,
                "a varied scene for training, drawn from --seed: ego 0-20 m/s (standing still too) with a gentle "
                "sway; cars 0-30 m/s (oncoming, crossing), box trucks, cyclists 3-8 m/s, pedestrians 0.5-2 m/s, "
                "some braking, accelerating or turning; parked cars, poles, trees; 2 cm range noise and dropped "
                "returns. --scale sets only the sensor. Convention: training seeds 1-999999, validation and test "
                "seeds from 1000000 (docs/own-data.md)");
  sub->add_option("--pedestrians", pedestrians,
                  "--variety: this many times the pedestrians (training data with more slow movers; 1 draws the "
                  "scene the seed always drew)")->capture_default_str()->check(CLI::Range(0.0, 20.0));
  static bool either_side = false;
  sub->add_flag("--either-side", either_side,
                "--variety: traffic keeps to the right or to the left (drawn from the seed) and the road's layout "
                "does not say which, so the side of the road gives no direction of motion away");
  static bool reversing_ego = false;
  sub->add_flag("--reversing-ego", reversing_ego,
                "--variety: half the moving egos drive backwards (reverse gear), as in a log read backwards in "
                "time, so the ego's own motion does not tell which way time runs");
  sub->add_flag("--force", force, "replace an existing file");
  return [] {
    if (pedestrians != 1.0 && !variety) throw Error("synth: --pedestrians needs --variety");
    if (either_side && !variety) throw Error("synth: --either-side needs --variety");
    if (reversing_ego && !variety) throw Error("synth: --reversing-ego needs --variety");
    synth::SceneOptions o = scale == "av2" ? synth::SceneOptions::av2() : synth::SceneOptions::tiny();
    if (beams) o.beams = beams;  // a denser sensor, e.g. 128 beams x 8000 steps for about 1 M points per sweep
    if (azimuth_steps) o.azimuth_steps = azimuth_steps;
    o.frames = frames;
    o.seed = seed;
    o.variety = variety;
    o.pedestrian_scale = pedestrians;
    o.either_side = either_side;
    o.reversing_ego = reversing_ego;
    auto f = synth::make_scene(o);
    if (eval_every) synth::add_eval_masks(f, eval_every, eval_radius);
    synth::write_log(out, f, force);
    size_t points = 0;
    for (const auto& x : f) points += x.points();
    std::printf("synth: %d frames, %zu points -> %s\n", frames, points, out.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
