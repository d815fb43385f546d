#pragma once
// The scene-flow metrics users compare against (docs/metrics.md): Three-way EPE with Dynamic IoU, and
// Bucketed Normalized EPE, over a flow file scored against a log's ground truth. Part of flow4d::tools.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API ThreeWayEpe {
  double foreground_dynamic = 0, background_static = 0, foreground_static = 0;  // mean EPE, m
  double three_way = 0;                                                         // their mean
  double dynamic_iou = 0;
};

struct FLOW4D_API MetricsReport {
  size_t frames = 0;
  size_t logs = 0;         // the logs scored (evaluate_split)
  ThreeWayEpe frame_mean;  // per-frame values averaged over frames (an empty subset counts 0), as OpenSceneFlow does
  ThreeWayEpe count_weighted;  // pooled over all points
  // Bucketed Normalized EPE per meta-class (background, car, other vehicles, pedestrian, wheeled VRU): the
  // static EPE and the normalized dynamic EPE; NaN where a class has no points.
  std::array<const char*, 5> classes{};
  std::array<double, 5> static_epe{}, dynamic_epe{};
  double mean_static = 0, mean_dynamic = 0;
  std::string table;       // the text `flow4d eval` prints
  std::string json;        // what `flow4d eval --json` writes
  std::string directions;  // per class, the predicted motion's length and direction against the true one's
};

// One frame's arrays, N points (3 floats per point where a vector), as the caller holds them.
struct FLOW4D_API EvalFrame {
  std::span<const float> points, flow, gt_flow, pose_flow;  // predicted flow, ground-truth flow, ego-motion flow
  std::span<const uint8_t> flow_is_valid;                   // N
  std::span<const uint8_t> flow_category_indices;           // N: 0 background, 1..30 AV2 classes
  std::span<const uint8_t> mask;                            // N points to score (non-ground, eval_mask); empty: all
};
// The same metrics over frames in memory. Throws flow4d::Error when a frame's arrays disagree on N.
FLOW4D_API MetricsReport evaluate_frames(std::span<const EvalFrame> frames);

// T p - p for every point: the flow of a static world seen from a vehicle moving from `pose` to
// `next_pose` (ego -> world, row-major 4x4), as the engine computes it for ground and out-of-range points.
// Throws flow4d::Error when a pose is not rigid (the check and the words of Engine::predict).
FLOW4D_API std::vector<float> pose_flow(std::span<const float> points, const std::array<float, 16>& pose,
                                        const std::array<float, 16>& next_pose);

// Every frame of the flow file `prediction` that the log `ground_truth` has ground truth for. Throws
// flow4d::Error when none match or a file cannot be read.
FLOW4D_API MetricsReport evaluate_flow_file(const std::string& prediction, const std::string& ground_truth);

// A split: predictions[i] scored against ground_truths[i], all frames in one report (frame means over every
// frame of every log, points and buckets pooled). Throws when the lists are empty or differ in length, or
// when any pair has no frame to score.
FLOW4D_API MetricsReport evaluate_flow_files(const std::vector<std::string>& predictions,
                                             const std::vector<std::string>& ground_truths);

// A split scored as one (`flow4d eval`): frame means over every frame of every log.
struct FLOW4D_API SplitEvalOptions {
  // One prediction per ground-truth log, paired in order; or one directory each: the --out-dir infer
  // --dataset wrote, and the directory of logs it read (every .h5 log in it, by name).
  std::vector<std::string> predictions, ground_truths;
  std::string result;  // the predictions are logs with in-log results: this dataset name
  std::string json;    // also write the metrics (and every bucket) here as JSON
  bool force = false;  // replace an existing json file (never one of the inputs)
};
FLOW4D_API MetricsReport evaluate_split(const SplitEvalOptions& options);

}  // namespace flow4d
